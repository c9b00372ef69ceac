"""`dgvf sweep`: many runs of one scenario as one question (grids of overrides x seeds).

points.py names the runs and their identities, execute.py runs one (in `dgvf sim` or as a real
`dgvf run`) on local worker processes or a Dask cluster, table.py keeps the rows and sums them up
per grid point with 95 % intervals, figures.py draws them, cli.py is the command.
"""
