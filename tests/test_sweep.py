"""`dgvf sweep`: grids x seeds as normal runs, a table, aggregates, a rerun that skips what it has,
and the same points on a real Dask scheduler with two workers started as their own processes.

Cost: about 25 s (table1-case1's 45 s in `dgvf sim` is a third of a second compiled; the
cluster's scheduler and workers take some seconds to start)."""

from __future__ import annotations

import csv
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dgvf.sweep.points import SweepError, parse_grid, parse_seeds, points
from dgvf.sweep.table import median_interval, wilson

DGVF = [sys.executable, "-m", "dgvf.cli"]


def read(path: Path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


def test_grids_and_seeds_are_parsed_and_bad_ones_named():
    g = parse_grid("faults.links=[{to=[1], loss={percent=5}}],[]")
    assert g.key == "faults.links" and g.values == ("[{to=[1], loss={percent=5}}]", "[]")
    assert parse_seeds("3..6") == (3, 4, 5, 6) and parse_seeds("1,9") == (1, 9)
    ps = points([parse_grid("gains.kc2=1,2"), parse_grid("gains.k=0.5,1")], (0, 1))
    assert len(ps) == 8 and ps[0].overrides == ("gains.kc2=1", "gains.k=0.5", "seed=0")
    for bad in ("gains.kc2", "=1,2", "gains.kc2=1,,2", "gains.kc2=1,1"):
        with pytest.raises(SweepError, match="--grid"):
            parse_grid(bad)
    for bad in ("5..2", "a..b", "1,1", "-1"):
        with pytest.raises(SweepError, match="--seeds"):
            parse_seeds(bad)


def test_intervals():
    lo, hi = wilson(50, 100)
    assert lo == pytest.approx(0.4038, abs=1e-4) and hi == pytest.approx(0.5962, abs=1e-4)
    assert wilson(10, 10)[1] == pytest.approx(1.0) and wilson(10, 10)[0] == pytest.approx(0.7225, abs=1e-4)
    med, a, b = median_interval(list(range(1, 101)))
    assert med == 50.5 and (a, b) == (41, 60)  # ranks 40 and 59 from 0: n/2 -+ 1.96 sqrt(n)/2
    assert math.isnan(median_interval([1.0, 2.0])[1])


def sweep(tmp_path, *extra):
    out = tmp_path / "sw"
    args = [*DGVF, "sweep", "table1-case1", "--grid", "gains.kc2=5,10,-1", "--seeds", "0..2",
            "--set", "duration=30", "--out", str(out), *extra]
    done = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return out, done


def test_a_sweep_is_a_table_of_normal_runs_and_a_rerun_skips_them(tmp_path):
    out, done = sweep(tmp_path, "--workers", "2", "--plot", str(tmp_path / "fig"))
    assert "6 points (0 done before)" in done.stdout
    runs = read(out / "runs.csv")
    assert len(runs) == 9  # kc2 = -1 is refused by the schema: three rows that say so
    refused = [r for r in runs if r["gains.kc2"] == "-1"]
    assert {r["status"] for r in refused} == {"refused"}
    assert all("gains.kc2" in r["reason"] for r in refused)
    ok = [r for r in runs if r["gains.kc2"] != "-1"]
    assert {r["status"] for r in ok} == {"ok"} and all(r["converged_at"] for r in ok)
    # seeds draw the scenario's random initial conditions: not the same run three times
    assert len({r["coord_error_max"] for r in ok if r["gains.kc2"] == "5"}) == 3
    agg = {r["gains.kc2"]: r for r in read(out / "aggregates.csv")}
    assert agg["5"]["runs"] == "3" and agg["5"]["converged"] == "3"
    assert agg["-1"]["failed"] == "3"
    # stronger coordination converges sooner (the consensus rate grows with kc)
    assert float(agg["10"]["converged_at_median"]) < float(agg["5"]["converged_at_median"])
    assert {p.name for p in (tmp_path / "fig").iterdir()} == {"converged_at_box.png",
                                                              "converged_at_cdf.png"}
    again, done = sweep(tmp_path, "--seeds", "0..3")  # one seed more: only its two points run
    assert "8 points (6 done before)" in done.stdout and "2 run(s)" in done.stdout
    assert read(again / "runs.csv")[:3] == runs[:3]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_same_points_on_a_dask_scheduler_with_two_worker_processes(tmp_path):
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    bin_dir = Path(sys.executable).parent
    logs = open(tmp_path / "dask.log", "w")
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    procs = [subprocess.Popen([str(bin_dir / "dask"), "scheduler", "--host", "127.0.0.1",
                               "--port", str(port), "--no-dashboard"], stdout=logs,
                              stderr=subprocess.STDOUT, env=env, start_new_session=True)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen(
                [str(bin_dir / "dask"), "worker", address, "--nworkers", "1", "--nthreads", "1",
                 "--no-dashboard"], stdout=logs, stderr=subprocess.STDOUT, env=env,
                start_new_session=True))
        from distributed import Client

        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=60)
            assert len(client.scheduler_info()["workers"]) == 2
        out, done = sweep(tmp_path, "--cluster", address)
        assert f"on {address}" in done.stdout
        local, _ = sweep(tmp_path / "local", "--workers", "1")
        ours = [{k: r[k] for k in ("gains.kc2", "seed", "status", "converged_at",
                                   "path_error_max")} for r in read(out / "runs.csv")]
        theirs = [{k: r[k] for k in ("gains.kc2", "seed", "status", "converged_at",
                                     "path_error_max")} for r in read(local / "runs.csv")]
        assert ours == theirs  # the same runs, bit for bit, wherever they ran
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        deadline = time.monotonic() + 20
        for p in procs:
            try:
                p.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        logs.close()


@pytest.mark.fleet
def test_a_point_in_run_mode_is_a_real_fleet_of_processes(tmp_path):
    """--mode run: each point a `dgvf run` (router, target, five agents, monitor); its row holds
    the real run's status and message count. About 10 s."""
    out = tmp_path / "sw"
    done = subprocess.run([*DGVF, "sweep", "paper-experiment-circle", "--mode", "run", "--seeds", "0",
                           "--set", "duration=6", "--time-scale", "2", "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    (row,) = read(out / "runs.csv")
    assert row["status"] == "completed", row
    assert int(row["messages_sent"]) > 0 and row["min_distance"]
