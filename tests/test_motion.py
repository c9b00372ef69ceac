"""The target's motions: deterministic functions of time, as every process needs them to be."""

import math
import textwrap

import pytest

from dgvf.core.curves import Circle
from dgvf.core.motion import PathMotion, RandomWalkMotion, ReplayMotion, WaypointsMotion
from dgvf.core.scenario import load


def test_waypoints_at_constant_speed_and_looping():
    m = WaypointsMotion(2, ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0)), speed=0.5, loop=True)
    assert m.position(0.0) == (0.0, 0.0)
    assert m.position(1.0) == pytest.approx((0.5, 0.0))
    assert m.position(3.0) == pytest.approx((1.0, 0.5))
    perimeter = 2 + math.sqrt(2)
    assert m.position(perimeter / 0.5 + 1.0) == pytest.approx((0.5, 0.0))
    stop = WaypointsMotion(2, ((0.0, 0.0), (1.0, 0.0)), speed=1.0, loop=False)
    assert stop.position(10.0) == (1.0, 0.0)


def test_random_walk_is_seeded_smooth_and_bounded():
    a = RandomWalkMotion(2, 0.3, 2.0, (0.0, 0.0), ((-1.0, -1.0), (1.0, 1.0)), seed=4)
    b = RandomWalkMotion(2, 0.3, 2.0, (0.0, 0.0), ((-1.0, -1.0), (1.0, 1.0)), seed=4)
    times = [k * 0.37 for k in range(400)]
    pa = [a.position(t) for t in reversed(times)]  # any order of queries gives the same path
    assert pa[::-1] == [b.position(t) for t in times]
    assert all(-1.0 <= c <= 1.0 for p in pa for c in p)
    speeds = [math.dist(a.position(t), a.position(t + 0.01)) / 0.01 for t in times[:100]]
    assert 0.05 < sum(speeds) / len(speeds) < 1.0
    assert RandomWalkMotion(2, 0.3, 2.0, (0.0, 0.0), None, seed=5).position(20.0) != a.position(20.0)


def test_replay_interpolates_and_loops():
    m = ReplayMotion(2, (0.0, 1.0, 3.0), ((0.0, 0.0), (1.0, 2.0), (3.0, 2.0)), loop=True)
    assert m.position(0.5) == pytest.approx((0.5, 1.0))
    assert m.position(2.0) == pytest.approx((2.0, 2.0))
    assert m.position(3.5) == pytest.approx((0.5, 1.0))


def test_path_velocity_is_exact():
    m = PathMotion(2, Circle(2.0), rate=0.5)
    assert m.velocity(1.0) == pytest.approx((-2 * 0.5 * math.sin(0.5), 2 * 0.5 * math.cos(0.5)))


def test_a_replay_scenario_loads_its_csv(tmp_path):
    (tmp_path / "track.csv").write_text("t,x,y\n0,0,0\n10,1,1\n")
    (tmp_path / "s.toml").write_text(textwrap.dedent("""
        name = "replay"
        dimension = 2
        duration = 5.0
        [interception]
        target = {}
        [[groups]]
        name = "a"
        count = 3
        orbit = { type = "circle", radius = 0.5 }
        [graph]
        type = "ring"
        [target]
        motion = { type = "replay", file = "track.csv" }
    """))
    s = load(tmp_path / "s.toml")
    assert s.target_motion.position(5.0) == pytest.approx((0.5, 0.5))
