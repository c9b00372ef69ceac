"""`dgvf sweep SCENARIO --grid KEY=V1,V2 ... --seeds A..B [--mode sim|run]`."""

from __future__ import annotations

import sys
import time
from pathlib import Path


def add_command(sub) -> None:
    from dgvf.runtime.argtypes import out_dir, positive

    p = sub.add_parser("sweep", help="many runs of a scenario: grids of overrides x seeds, "
                       "one table, aggregates with 95 %% intervals")
    p.add_argument("scenario", help="a scenario file or a built-in name (see `dgvf list`)")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="a scenario key and its values (TOML, as for --set); repeat for a product")
    p.add_argument("--seeds", metavar="A..B", help="seeds of the scenario's random draws "
                   "(initial positions, ranges): A..B, N or N1,N2,... (default: its own seed)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="an override for every point")
    p.add_argument("--mode", choices=("sim", "run"), default="sim",
                   help="sim (default): `dgvf sim`, in simulated time; run: every robot its own "
                   "process (`dgvf run`, wall-clock time), one point at a time unless --workers")
    p.add_argument("--time-scale", type=positive, default=1.0, metavar="X",
                   help="--mode run: simulated seconds per wall second (as for `dgvf run`)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: every core for sim, 1 for run)")
    p.add_argument("--cluster", metavar="tcp://HOST:8786",
                   help="run the points on a Dask cluster (dask scheduler + dask worker)")
    p.add_argument("--out", type=lambda t: Path(out_dir(t)), metavar="DIR",
                   help="results (default: out/sweep-SCENARIO); a rerun skips the points it has")
    p.add_argument("--plot", type=lambda t: Path(out_dir(t)), metavar="DIR",
                   help="write the figures (box per grid point, CDF, map for two grid keys)")
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args) -> int:
    import os

    from dgvf.core.scenario import ScenarioError, load
    from dgvf.progress import Progress
    from dgvf.sweep import execute, figures, table
    from dgvf.sweep.points import SweepError, identity, parse_grid, parse_seeds, points

    try:
        grids = [parse_grid(g) for g in args.grid]
        seeds = parse_seeds(args.seeds) if args.seeds else None
        if args.workers is not None and args.workers < 1:
            raise SweepError(f"--workers {args.workers}: at least 1")
    except SweepError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    keys = [g.key for g in grids]
    if len(set(keys)) != len(keys):
        print("error: --grid: a key given twice", file=sys.stderr)
        return 2
    base = tuple(args.overrides)
    name = load(args.scenario, list(base)).name  # a bad scenario or --set is refused here
    # the time scale changes what a real run measures: another point
    mode = args.mode if args.mode == "sim" else f"run at time scale {args.time_scale!r}"
    plan, refused = [], []
    for p in points(grids, seeds):
        try:
            plan.append((identity(args.scenario, mode, base, p), p))
        except ScenarioError as e:  # a grid value the schema refuses: a row, not the end
            refused.append((p, str(e)))
    if refused and not plan:
        print(f"error: no point of the sweep loads: {refused[0][1]}", file=sys.stderr)
        return 2
    out = args.out or Path("out") / f"sweep-{name}"
    store = table.Store(out)
    todo = [(k, p) for k, p in plan if not store.has(k)]
    for p, reason in refused:
        print(f"refused: {p.label} seed {p.seed}: {reason}", file=sys.stderr)
    workers = args.workers or ((os.cpu_count() or 1) if args.mode == "sim" else 1)
    where = args.cluster or f"{workers} local worker(s)"
    print(f"{name}: {len(plan)} points ({len(plan) - len(todo)} done before), {args.mode} mode, "
          f"on {where}; results in {out}", flush=True)
    progress = Progress(f"sweep {name}", len(todo), unit="runs", delay=0.0)
    points_by_key = dict(todo)
    tasks = [(k, (args.scenario, args.mode, base, p.overrides, args.time_scale)) for k, p in todo]
    t0, done = time.monotonic(), 0
    try:
        for key, row in execute.engine(args.cluster, workers)(tasks):
            store.put(key, points_by_key[key], row)
            done += 1
            progress.update(done, f"last: {row['status']}")
    except KeyboardInterrupt:
        print(f"interrupted after {done} of {len(todo)}: run the same command to go on",
              file=sys.stderr)
        return 130
    finally:
        progress.close()
    elapsed = time.monotonic() - t0
    rows = table.rows(store, plan, refused)
    table.write_csv(out / "runs.csv", rows)
    agg = table.aggregate(rows, keys)
    table.write_csv(out / "aggregates.csv", agg)
    table.print_aggregates(agg, keys)
    rate = f", {done / elapsed * 60:.1f} runs/min" if done and elapsed > 0 else ""
    print(f"{done} run(s) in {elapsed:.1f} s{rate}; {out / 'runs.csv'}, {out / 'aggregates.csv'}")
    if args.plot:
        for path in figures.write_all(rows, agg, keys, args.plot):
            print(f"figure: {path}")
    return 0
