"""The real-robot shape, measured: external plant against internal, and the safety filter.

    python bench/real_robots.py [--only NAME ...] [--duration S] [--time-scale X] [--filter-cost-only]

Each row is one `dgvf run` with every robot its own process, a real router and the monitor.
*internal*: each agent integrates its robot. *external*: `dgvf plant` stands in for the robots
and the motion-capture system (commands act after `plant.latency_ms`, poses carry
`plant.pose_noise_std` of noise), and the agents only read poses and send commands. Printed:
converged_at, the final path and coordination errors, the closest two robots came over the
run (in the monitor's samples, and, with the external plant, in the true positions at every plant
tick), and the samples in which a pair was closer than the safety distance (when the filter is on).

Then the cost of the CBF filter per call, in-process, against the number of robots sensed.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

from dgvf.runtime.harness import LiveRun

LATENCY = ["--plant", "external", "--set", "plant.latency_ms=30"]
# 5 mm of pose noise: the measured path error cannot stay below the scenarios' 5 mm tolerance
# (the worst of five robots over every sample reaches 4 sigma), so these rows count convergence at
# 30 mm (6 sigma).
NOISY = [*LATENCY, "--set", "plant.pose_noise_std=0.005", "--set", "tolerances.path=0.03"]
# The filter keeps unicycles' lookahead points D + 2 x 0.05 m apart: D must leave room for the final
# spacing (0.27 m on the star, 0.28 m on the circle; with D = 0.1 the star's points come closer than
# 0.2 m on every lap and the filter holds the path error at 1.7e-2 m).
EXPERIMENT_DISTANCE = 0.05
FORMATION_DISTANCE = 0.5   # m, paper-formation: below the closest final spacing of its letters (0.79 m)
# m: the filter caps speeds at (R - D) / (4 horizon), at least 14 m/s here at 25 Hz (`dgvf check`)
FORMATION_RANGE = 5.0

CASES = {}
for name in ("circle", "star"):
    scenario = f"paper-experiment-{name}"
    CASES[f"experiment-{name}, internal"] = dict(scenario=scenario, args=[])
    CASES[f"experiment-{name}, external 30 ms"] = dict(scenario=scenario, args=LATENCY)
    CASES[f"experiment-{name}, external 30 ms, 5 mm noise"] = dict(scenario=scenario, args=NOISY)
    CASES[f"experiment-{name}, external 30 ms, 5 mm noise, filter D = {EXPERIMENT_DISTANCE} m"] = dict(
        scenario=scenario, args=[*NOISY, "--set", f"safety.distance={EXPERIMENT_DISTANCE}"])
FORMATION = ["--plant", "external", "--set", "plant.pose_rate_hz=25", "--set", "safety.sensed_rate_hz=25"]
CASES["formation 82, external, no filter"] = dict(scenario="paper-formation", args=FORMATION)
CASES[f"formation 82, external, filter D = {FORMATION_DISTANCE} m, range {FORMATION_RANGE:g} m"] = dict(
    scenario="paper-formation", args=[*FORMATION, "--set", f"safety.distance={FORMATION_DISTANCE}",
                                      "--set", f"safety.sensing_range={FORMATION_RANGE}"])


def case(name: str, spec: dict, duration: float | None, out: Path, time_scale: float = 1.0) -> dict:
    args = [spec["scenario"], *spec["args"], "--time-scale", str(time_scale)]
    if duration is not None:
        args += ["--duration", str(duration)]
    run = LiveRun(args, out)
    try:
        code, summary, _ = run.wait(900)
    finally:
        run.stop()
    final, safety = summary["final"], summary["safety"]
    plant_log = out / "logs" / "plant.log"
    found = re.search(r"closest pair \(true positions, every tick\): ([0-9.e+-]+|inf) m",
                      plant_log.read_text()) if plant_log.exists() else None
    coord = [c for c in final["coord_error_max"] if c is not None]
    return {"case": name, "exit": code, "status": summary["status"], "converged_at": summary["converged_at"],
            "path": final["path_error_max"], "coord": max(coord) if coord else float("nan"),
            "filtered_ticks": summary["messages"]["safety_filter"]["ticks_changed"],
            "sidesteps": summary["messages"]["safety_filter"]["sidesteps"],
            "min_distance": safety["min_distance"], "distance": safety["distance"],
            "true_min_distance": float(found.group(1)) if found else None,
            "samples_closer": safety["samples_with_violations"], "stopped": safety["stopped_at_the_end"],
            "died": summary["processes"]["died"]}


def _num(x, fmt: str) -> str:
    """A number of the summary, or n/a where no robot reported it."""
    return "n/a" if x is None else format(x, fmt)


def filter_cost(repeats: int = 5, calls: int = 20000) -> list[tuple[int, float, float]]:
    """Microseconds per filter call with k robots sensed around a robot heading into them: from
    positions alone, and with velocities (the robot moving at its command, the others standing)."""
    import math

    from dgvf.core.safety import SafetyFilter

    f = SafetyFilter(distance=0.1, gamma=2.0, lookahead=0.05)
    out = []
    for k in (0, 1, 2, 4, 8):
        others = [(0.15 * math.cos(2 * math.pi * j / max(k, 1)) + 0.05, 0.15 * math.sin(2 * math.pi * j / max(k, 1)))
                  for j in range(k)]
        medians = []
        for velocities in ({}, {"own": (0.2, 0.0), "theirs": [(0.0, 0.0)] * k}):
            times = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                for _ in range(calls):
                    f((0.2, 0.0), others, **velocities)
                times.append((time.perf_counter() - t0) / calls * 1e6)
            medians.append(statistics.median(times))
        out.append((k, *medians))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="substrings of the case names to run")
    ap.add_argument("--duration", type=float, help="override every run's duration (s)")
    ap.add_argument("--time-scale", type=float, default=1.0,
                    help="simulated seconds per wall second (below 1 for a machine that cannot keep up)")
    ap.add_argument("--filter-cost-only", action="store_true")
    args = ap.parse_args()
    rows = []
    if not args.filter_cost_only:
        for name, spec in CASES.items():
            if args.only and not any(o in name for o in args.only):
                continue
            with tempfile.TemporaryDirectory() as d:
                row = case(name, spec, args.duration, Path(d), args.time_scale)
            rows.append(row)
            print(json.dumps(row), flush=True)
        print("\n| case | status | converged at (s) | final path (m) | final coord | closest pair (m) "
              "| closest, every plant tick (m) | samples closer than D | ticks the filter changed (sidesteps) |")
        print("|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            conv = "never" if r["converged_at"] is None else f"{r['converged_at']:.2f}"
            closer = f"{r['samples_closer']} (D = {r['distance']:g} m)" if r["distance"] else "(no filter)"
            print(f"| {r['case']} | {r['status']} | {conv} | {_num(r['path'], '.2e')} | {_num(r['coord'], '.2e')} "
                  f"| {_num(r['min_distance'], '.3f')} | {_num(r['true_min_distance'], '.3f')} | {closer} "
                  f"| {r['filtered_ticks']} ({r['sidesteps']}) |")
    print("\nCBF filter per call (median of 5 x 20000 calls): positions only, with velocities")
    for k, alone, moving in filter_cost():
        print(f"  {k} robots sensed: {alone:.2f} us, {moving:.2f} us")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
