"""The MuJoCo plant's world (plant/physics.py) against the clock: how much faster than real time
the physics and the robots' onboard controllers run, on one core, for the fleets the issue names.

    python bench/plant_physics.py [--seconds 20] [--rates 500 1000]

Each case builds the plant's world of a built-in scenario (every robot at its start pose) and
drives every robot with commands at the agents' rate for --seconds simulated seconds, the plant
stepping to its 100 Hz pose clock as `dgvf plant` does (poses read from the physics each tick,
the commands taken at every onboard controller tick, contacts checked every physics step):
paper-circumnavigation's 27 ground robots driving arcs (v = 0.15 m/s, omega = 0.5 rad/s) and
paper-enclosing's 10 quadrotors flying a slow helix (velocity setpoint (cos t, sin t, 0.2) m/s).
The real-time factor is simulated seconds per wall second of the plant's world (physics,
onboard controllers, contacts, the poses), median of --repeats runs. Goal: at least 5 at 500 Hz.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

from dgvf.core.scenario import load
from dgvf.plant.physics import PhysicsFleet

CASES = {
    "ground robots (paper-circumnavigation, 27)": ("paper-circumnavigation", lambda t: (0.15, 0.5)),
    "quadrotors (paper-enclosing, 10)": ("paper-enclosing", lambda t: (math.cos(t), math.sin(t), 0.2)),
}


def run(scenario: str, command, rate: float, seconds: float) -> tuple[float, int]:
    s = load(scenario, ["plant.kind=external", "plant.engine=mujoco", f"plant.physics_rate_hz={rate}",
                        f"plant.ground.controller_rate_hz={min(rate, 500)}",
                        f"plant.quadrotor.attitude_rate_hz={min(rate, 500)}"])
    fleet = PhysicsFleet(s)
    period, every = 0.01, 3   # poses at 100 Hz, commands at ~33 Hz
    began = time.perf_counter()
    for k in range(round(seconds / period)):
        t = k * period
        if k % every == 0:
            u = command(t)
            for r in fleet.robots:
                r.command(t, u)
        fleet.step(t, period)
        for i in range(s.count):
            fleet.measured(i)
    wall = time.perf_counter() - began
    return seconds / wall, sum(fleet.collisions.values())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rates", type=float, nargs="+", default=[500.0, 1000.0])
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    print(f"{'fleet':44s} {'physics':>9s} {'real-time factor':>17s} {'collisions':>10s}")
    for name, (scenario, command) in CASES.items():
        for rate in a.rates:
            runs = [run(scenario, command, rate, a.seconds) for _ in range(a.repeats)]
            rtf = statistics.median(r for r, _ in runs)
            print(f"{name:44s} {rate:7.0f}Hz {rtf:17.1f} {runs[0][1]:10d}", flush=True)


if __name__ == "__main__":
    main()
