"""The controller-only agents with `dgvf plant` as their robots, in lock step (dgvf.runtime.lockstep):
the real agent, plant, target and monitor loops on one virtual clock, so what is checked is
the control with latency, noise and the CBF filter, the same way every run.
tests/test_real_robots.py runs the same over real processes and a router."""

from __future__ import annotations

import itertools
import math

import numpy as np

from dgvf.runtime.lockstep import Lockstep

CIRCLE = "paper-experiment-circle"
#: the setting of the real test: 30 ms actuation latency, 5 mm of pose noise (the path error is
#: measured on the noisy poses, so it is judged at 30 mm), the filter at D = 0.02 m
NOISY = ["plant.kind=external", "plant.latency_ms=30", "plant.pose_noise_std=0.005", "tolerances.path=0.03",
         "safety.distance=0.02"]


def test_the_experiment_converges_with_an_external_plant():
    """As tests/test_real_robots.py judges it, on one seeded run: most of the second half's
    samples within tolerance, the true positions never closer than D (every plant tick), the
    filter active, from a start outside the filter's kept distance (bench/plant_convergence.py has
    the distribution over 240 seeds)."""
    from dgvf.core.scenario.check import unsafe_start

    fleet = Lockstep(CIRCLE, [*NOISY, "duration=30"])
    assert unsafe_start(fleet.s) == []
    summary = fleet.run()
    assert summary["status"] == "completed" and summary["safety"]["stopped_at_the_end"] == []
    series, tol = fleet.monitor.obs.series, summary["tolerances"]
    t, ok = np.array(series.t), np.array(series.within(tol["path"], tol["coord"]))
    assert ok[t >= 15.0].mean() >= 0.75, np.array(series.maxima()[1])[(t >= 15.0) & ~ok]
    assert fleet.plant.closest[0] >= 0.02
    assert summary["messages"]["safety_filter"]["ticks_changed"] > 0


def head_on(distance: float) -> tuple[float, list[list[tuple[float, float]]]]:
    """safety-head-on for 20 s: the closest the two robots came (true positions, every plant
    tick) and their tracks."""
    fleet = Lockstep("safety-head-on", ["duration=20", f"safety.distance={distance}"])
    tracks: list[list[tuple[float, float]]] = [[], []]

    def look():
        for i, r in enumerate(fleet.plant.fleet.robots):
            tracks[i].append(tuple(r.x))

    for k in range(1, 200):
        fleet.script.at(0.1 * k, look)
    summary = fleet.run()
    assert summary["status"] == "completed"
    return fleet.plant.closest[0], tracks


def turned(track) -> float:
    """The angle swept around the circle's centre, unwrapped."""
    angles = [math.atan2(y, x) for x, y in track]
    return sum(math.remainder(b - a, 2 * math.pi) for a, b in itertools.pairwise(angles))


def test_two_robots_sent_head_on_pass_each_other_and_never_come_closer_than_the_safety_distance():
    """Two unicycles go round one circle in opposite directions and meet head-on at t = 5.2 s and
    15.7 s: with the filter (D = 0.1 m) their centres never come closer than D and each goes on
    round the circle in its own direction; without it they drive through each other, which the
    same measurement sees."""
    closest, tracks = head_on(0.1)
    assert closest >= 0.1, closest
    # nominally 0.3 rad/s for 20 s = 6 rad: past both meetings (at pi/2 and 3 pi/2 from the start)
    assert turned(tracks[0]) > 3 * math.pi / 2 + 0.5 and turned(tracks[1]) < -(3 * math.pi / 2 + 0.5)
    unfiltered, _ = head_on(0.0)
    assert unfiltered < 0.02, unfiltered
