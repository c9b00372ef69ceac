"""How converged_at and the final path error of the external-plant experiment are distributed.

    python bench/plant_convergence.py [--runs 30] [--first 0] [--real 0] [--duration 30] [--set KEY=VALUE ...]

paper-experiment-circle with `dgvf plant` as the robots (30 ms actuation latency, 5 mm of pose
noise, the path judged at 30 mm, the CBF filter at D = 0.02 m), the setting of
tests/test_real_robots.py. Each lock-step run (dgvf.runtime.lockstep: the real loops on one
virtual clock) takes its own seed (`seed=K`: the plant's pose noise and the target's); each real
run (`--real N`, `dgvf run` with every robot its own process) takes seed 0 and the machine's
timing. Printed per set: converged_at (quantiles, and how many never converged); over the second
half of the run, the share of samples within tolerance, the median and the largest path error
(the worst robot of each sample); the closest pair, and the ticks the filter changed.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

import numpy as np

SETTING = ["plant.kind=external", "plant.latency_ms=30", "plant.pose_noise_std=0.005", "tolerances.path=0.03",
           "safety.distance=0.02"]
CIRCLE = "paper-experiment-circle"
HALF = 0.5    # the second half of the run is judged


def row(summary: dict, times, path, coord, complete, true_closest: float) -> dict:
    tol = summary["tolerances"]
    t, path, coord, complete = (np.asarray(v, dtype=float) for v in (times, path, coord, complete))
    tail = t >= HALF * t[-1]
    ok = (path <= tol["path"]) & (coord <= tol["coord"]) & (complete > 0)
    return {"converged_at": summary["converged_at"], "tail_ok": float(ok[tail].mean()),
            "tail_path_median": float(np.nanmedian(path[tail])), "tail_path_max": float(np.nanmax(path[tail])),
            "min_distance": summary["safety"]["min_distance"], "true_closest": true_closest,
            "filtered": summary["messages"]["safety_filter"]["ticks_changed"]}


def lockstep(seed: int, duration: float, extra: list[str]) -> dict:
    from dgvf.runtime.lockstep import Lockstep

    fleet = Lockstep(CIRCLE, [*SETTING, *extra, f"duration={duration}", f"seed={seed}"])
    summary = fleet.run()
    series = fleet.monitor.obs.series
    return row(summary, *series.maxima(), [series.complete(k) for k in range(len(series))], fleet.plant.closest[0])


def real(duration: float, extra: list[str]) -> dict:
    from dgvf.monitor.series import read
    from dgvf.runtime.harness import LiveRun

    with tempfile.TemporaryDirectory() as tmp:
        args = [CIRCLE, "--duration", str(duration)]
        for o in [*SETTING, *extra]:
            args += ["--set", o]
        with LiveRun(args, Path(tmp)) as run:
            code, summary, _ = run.wait(duration * 4 + 120)
        if code != 0:
            print(f"a real run ended with {code}: {summary.get('status')}", flush=True)
        series = read(Path(tmp) / "recording.rrd")
        closest = true_closest((Path(tmp) / "logs" / "plant.log").read_text())
    return row(summary, *series.maxima(), [series.complete(k) for k in range(len(series))], closest)


def true_closest(plant_log: str) -> float:
    """The closest two robots came, true positions at every plant tick, from `dgvf plant`'s log."""
    line = next(x for x in plant_log.splitlines() if "closest pair (true positions" in x)
    return float(line.split("):", 1)[1].split()[0])


def report(name: str, rows: list[dict]) -> None:
    conv = sorted(r["converged_at"] for r in rows if r["converged_at"] is not None)
    never = len(rows) - len(conv)
    q = (lambda p: conv[min(len(conv) - 1, int(p * len(conv)))]) if conv else (lambda p: None)
    print(f"{name}: {len(rows)} runs; converged_at median {statistics.median(conv) if conv else None}, "
          f"p90 {q(0.9)}, max {conv[-1] if conv else None}, never {never}")
    ok = sorted(r["tail_ok"] for r in rows)
    print(f"  second half: share within tolerance min {ok[0]:.3f}, p10 {ok[len(ok) // 10]:.3f}, median "
          f"{statistics.median(ok):.3f}; median path error max {max(r['tail_path_median'] for r in rows):.4f} m; "
          f"path error max {max(r['tail_path_max'] for r in rows):.4f} m (median of runs "
          f"{statistics.median(r['tail_path_max'] for r in rows):.4f}); closest pair "
          f"{min(r['min_distance'] for r in rows):.4f} m in the samples (noisy poses), "
          f"{min(r['true_closest'] for r in rows):.4f} m true; filter changed ticks median "
          f"{statistics.median(r['filtered'] for r in rows)}")
    print("  share within tolerance: " + " ".join(f"{r['tail_ok']:.2f}" for r in rows))
    print("  second half's largest path error: " + " ".join(f"{r['tail_path_max']:.3f}" for r in rows))
    print("  true closest pair: " + " ".join(f"{r['true_closest']:.3f}" for r in rows))
    print("  converged_at: " + " ".join("never" if r["converged_at"] is None else f"{r['converged_at']:g}"
                                        for r in rows), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=30, help="lock-step runs (seeds FIRST..FIRST+N-1)")
    ap.add_argument("--first", type=int, default=0, help="the first lock-step seed")
    ap.add_argument("--real", type=int, default=0, help="real `dgvf run` fleets")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()
    if args.runs:
        report("lock step", [lockstep(args.first + k, args.duration, args.set) for k in range(args.runs)])
    if args.real:
        report("real processes", [real(args.duration, args.set) for _ in range(args.real)])


if __name__ == "__main__":
    main()
