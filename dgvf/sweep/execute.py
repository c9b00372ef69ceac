"""One point of a sweep as a normal run, and the engines that run many: local worker processes
or a Dask cluster (dask's `distributed`, imported only for ``--cluster``).

A point that fails is a row with its reason, never the sweep's end: a grid value the schema
refuses, a run whose dynamics are not resolvable, a `dgvf run` that exits with an error.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

#: the columns every row has, after the grid keys and the seed (table.py)
RESULT_COLUMNS = ("status", "reason", "converged_at", "path_error_max", "coord_error_max",
                  "speed_error_max", "messages_sent", "min_distance", "wall_s")


def row_from_summary(summary: dict, wall: float, min_distance: float | None = None) -> dict:
    final = summary.get("final", {})
    sent = summary.get("messages", {}).get("sent") if isinstance(summary.get("messages"), dict) \
        else None
    safety = summary.get("safety") or {}
    if min_distance is None:
        min_distance = safety.get("min_distance")
    return {"status": summary.get("status", "ok"), "reason": summary.get("reason", ""),
            "converged_at": summary.get("converged_at"),
            "path_error_max": final.get("path_error_max"),
            "coord_error_max": max(final.get("coord_error_max") or [math.nan]),
            "speed_error_max": max(final.get("speed_error_max") or [math.nan]),
            "messages_sent": sent, "min_distance": min_distance, "wall_s": round(wall, 3)}


def failed(reason: str, wall: float) -> dict:
    row = dict.fromkeys(RESULT_COLUMNS)
    row.update(status="failed", reason=reason, wall_s=round(wall, 3))
    return row


def closest_pair(positions) -> float | None:
    """The smallest distance (m) between two robots over the recorded samples (fleets of up to 200
    robots; larger ones are left out: N^2 per sample)."""
    import numpy as np

    if positions is None or positions.shape[1] < 2 or positions.shape[1] > 200:
        return None
    d = positions[:, :, None, :] - positions[:, None, :, :]
    dist = np.sqrt((d * d).sum(axis=-1))
    n = positions.shape[1]
    dist[:, np.arange(n), np.arange(n)] = np.inf
    return round(float(dist.min()), 6)


def run_point(scenario: str, mode: str, base: tuple[str, ...], overrides: tuple[str, ...],
              time_scale: float = 1.0) -> dict:
    """One run: ``mode`` "sim" (`dgvf sim`, the compiled engine where it applies) or "run" (every
    robot its own process, `dgvf run`, ``time_scale`` simulated seconds per wall second)."""
    t0 = time.perf_counter()
    try:
        if mode == "sim":
            from dgvf.core.scenario import load
            from dgvf.core.sim import simulate

            r = simulate(load(scenario, [*base, *overrides]), engine="auto")
            return row_from_summary(r.summary(), time.perf_counter() - t0,
                                    closest_pair(r.positions))
        return _real_run(scenario, [*base, *overrides], time_scale, t0)
    except Exception as e:  # a point's failure is a row: the sweep goes on
        return failed(f"{type(e).__name__}: {e}", time.perf_counter() - t0)


def _real_run(scenario: str, overrides: list[str], time_scale: float, t0: float) -> dict:
    with tempfile.TemporaryDirectory(prefix="dgvf-sweep-") as tmp:
        summary = Path(tmp) / "summary.json"
        args = [sys.executable, "-m", "dgvf.cli", "run", scenario, "--out", tmp,
                "--summary", str(summary), "--time-scale", repr(time_scale)]
        for o in overrides:
            args += ["--set", o]
        done = subprocess.run(args, capture_output=True, text=True)
        if not summary.exists():
            tail = (done.stderr.strip().splitlines() or ["no output"])[-1]
            return failed(f"dgvf run exited {done.returncode}: {tail}", time.perf_counter() - t0)
        data = json.loads(summary.read_text())
        return row_from_summary(data, time.perf_counter() - t0)


Task = tuple[str, tuple]  # (the point's key, run_point's arguments)


def run_local(tasks: list[Task], workers: int) -> Iterator[tuple[str, dict]]:
    """(key, row) as the points finish, on ``workers`` processes of this machine."""
    if workers <= 1:
        for key, args in tasks:
            yield key, run_point(*args)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn: a worker starts clean (no inherited threads of rich or of a Zenoh session)
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(run_point, *args): key for key, args in tasks}
        for f in as_completed(futures):
            yield futures[f], f.result()


def run_cluster(tasks: list[Task], address: str) -> Iterator[tuple[str, dict]]:
    """The same on a Dask cluster (``dask scheduler`` and ``dask worker`` processes, here or on
    other machines with dgvf installed): one task per point."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise SystemExit("error: --cluster needs dask's distributed: pip install 'dgvf[cluster]'") \
            from None
    client = Client(address, timeout="20s")
    try:
        futures = {client.submit(run_point, *args, key=f"dgvf-{key}", pure=False): key
                   for key, args in tasks}
        for f in as_completed(futures):
            yield futures[f], f.result()
    finally:
        client.close()


def engine(cluster: str | None, workers: int) -> Callable[[list[Task]], Iterable[tuple[str, dict]]]:
    if cluster:
        return lambda tasks: run_cluster(tasks, cluster)
    return lambda tasks: run_local(tasks, workers)
