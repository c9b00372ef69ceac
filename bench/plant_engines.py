"""The kinematic stand-in against the MuJoCo plant, side by side: the same fleets in lock step
(dgvf.runtime.lockstep: the real agent, plant, target and monitor loops on one virtual clock, so
each row is one deterministic run), once with each `plant.engine`.

    python bench/plant_engines.py [--cases circle noisy head-on head-on-unfiltered quadrotors
                                   quadrotors-unfiltered]

Per case and engine: the summary's status, converged_at, final path and coordination errors,
the second half's largest path error, the closest two robots came (true positions, every plant
tick), the collisions the physics counted (and for how long robots touched), and the plant
world's real-time factor (wall time of the plant's world in this process: the lock step runs
every agent in it too, so this is not bench/plant_physics.py's one-core figure).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_physics import QUADROTOR_ENCLOSING  # the tests' quadrotor scale

from dgvf.runtime.lockstep import Lockstep

NOISY = ["plant.latency_ms=30", "plant.pose_noise_std=0.005", "tolerances.path=0.03", "safety.distance=0.02",
         "duration=30"]
CASES = {
    "circle": ("paper-experiment-circle", []),
    "noisy": ("paper-experiment-circle", NOISY),
    "head-on": ("safety-head-on", ["duration=20"]),
    "head-on-unfiltered": ("safety-head-on", ["duration=20", "safety.distance=0"]),
    "quadrotors": ("paper-enclosing", [*QUADROTOR_ENCLOSING, "duration=60"]),
    # the same fleet without the filter and the speed limit: its transient from random starts
    "quadrotors-unfiltered": ("paper-enclosing", [*(o for o in QUADROTOR_ENCLOSING if not o.startswith(
        ("safety.", "robot.v_max"))), "duration=30"]),
}


def row(case: str, engine: str) -> str:
    scenario, overrides = CASES[case]
    fleet = Lockstep(scenario, [*overrides, "plant.kind=external", f"plant.engine={engine}"])
    s = fleet.run()
    series = fleet.monitor.obs.series
    t, path = np.array(series.t), np.array(series.maxima()[1])
    plant = s["plant"]
    touch = "n/a" if plant["collisions"] is None else f"{plant['collisions']} ({plant['contact_time']:.2f} s)"
    conv = "never" if s["converged_at"] is None else f"{s['converged_at']:.1f}"
    return (f"| {case} | {engine} | {s['status']} | {conv} | {s['final']['path_error_max']:.2e} | "
            f"{max(s['final']['coord_error_max']):.2e} | {path[t >= t[-1] / 2].max():.2e} | "
            f"{fleet.plant.closest[0]:.3f} | {touch} | {plant['real_time_factor']:.0f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    a = ap.parse_args()
    print("| case | engine | status | converged at (s) | final path (m) | final coord | path, 2nd half max (m) "
          "| closest pair (m) | collisions (touching) | world's real-time factor |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for case in a.cases:
        for engine in ("kinematic", "mujoco"):
            print(row(case, engine), flush=True)


if __name__ == "__main__":
    main()
