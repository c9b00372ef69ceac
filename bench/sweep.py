"""`dgvf sweep` throughput: sim runs per minute with 1 and 2 local workers, and on a Dask cluster
(a scheduler and two single-threaded workers started here as their own processes).

    python bench/sweep.py [--scenario table1-case1] [--seeds 0..39]

Each configuration sweeps the same points into a fresh results folder (nothing skipped), after one
run that compiles the scenario's kernel; printed: wall time, runs per minute, the 2-worker speed-up
over 1, and the cluster's overhead per run against 2 local workers.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DGVF = [sys.executable, "-m", "dgvf.cli"]


def sweep(scenario: str, seeds: str, out: Path, *extra: str) -> tuple[float, int]:
    t0 = time.perf_counter()
    done = subprocess.run([*DGVF, "sweep", scenario, "--seeds", seeds, "--out", str(out), *extra],
                          capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    runs = int(re.search(r"(\d+) run\(s\) in", done.stdout).group(1))
    return wall, runs


def cluster() -> tuple[str, list[subprocess.Popen]]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    dask = str(Path(sys.executable).parent / "dask")
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "start_new_session": True}
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], **quiet)]
    procs += [subprocess.Popen([dask, "worker", address, "--nworkers", "1", "--nthreads", "1",
                                "--no-dashboard"], **quiet) for _ in range(2)]
    from distributed import Client

    with Client(address, timeout="60s") as c:
        c.wait_for_workers(2, timeout=60)
    return address, procs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="table1-case1")
    ap.add_argument("--seeds", default="0..39")
    args = ap.parse_args()
    print(f"# {time.strftime('%Y-%m-%d')}, {os.cpu_count()} cores, {args.scenario} seeds "
          f"{args.seeds}, sim mode")
    with tempfile.TemporaryDirectory() as tmp:
        sweep(args.scenario, "0", Path(tmp) / "warm", "--workers", "1")  # compile the kernel
        results = {}
        for label, extra in (("1 worker", ("--workers", "1")), ("2 workers", ("--workers", "2"))):
            results[label] = sweep(args.scenario, args.seeds, Path(tmp) / label, *extra)
        address, procs = cluster()
        try:
            results["dask, 2 workers"] = sweep(args.scenario, args.seeds, Path(tmp) / "dask",
                                               "--cluster", address)
        finally:
            for p in procs:
                os.killpg(p.pid, signal.SIGTERM)
            for p in procs:
                p.wait(30)
    print(f"{'engine':<16} {'runs':>5} {'wall s':>8} {'runs/min':>9}")
    for label, (wall, runs) in results.items():
        print(f"{label:<16} {runs:>5} {wall:>8.1f} {runs / wall * 60:>9.1f}")
    (w1, n), (w2, _), (wd, _) = results.values()
    print(f"2 workers / 1 worker: {w1 / w2:.2f}x; the cluster's overhead per run against 2 local "
          f"workers: {(wd - w2) / n * 1000:.0f} ms")


if __name__ == "__main__":
    main()
