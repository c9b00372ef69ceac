"""The stand-in hardware: commands act after the actuation latency, saturated to the model's
limits, robots stop without commands, unicycles move on exact arcs, and the sensor sees the
robots in range."""

import math

import pytest

from dgvf.core.scenario.build import load
from dgvf.plant.robots import Fleet, Robot


def test_a_command_acts_after_the_latency_and_is_saturated():
    r = Robot(2, unicycle=True, x=[0.0, 0.0], theta=0.0, v_max=0.2, omega_max=4.0, latency=0.03,
              command_timeout=0.3)
    r.command(0.0, (1.0, 10.0))
    assert r.queue[0] == (0.03, (0.2, 4.0))
    r.step(0.0, 0.01)
    assert r.x == [0.0, 0.0]  # not yet
    r.step(0.03, 0.01)
    assert r.x[0] > 0.0 and r.theta == pytest.approx(0.04)


def test_a_unicycle_moves_on_the_exact_arc():
    r = Robot(2, unicycle=True, x=[0.0, 0.0], theta=0.0)
    for k in range(100):  # a quarter turn of radius 1 in 100 steps, commanded at each
        r.command(k * math.pi / 200, (1.0, 1.0))
        r.step(k * math.pi / 200, math.pi / 200)
    assert r.x == pytest.approx([1.0, 1.0]) and r.theta == pytest.approx(math.pi / 2)


def test_a_robot_without_commands_stops():
    r = Robot(2, unicycle=False, x=[0.0, 0.0], theta=0.0, command_timeout=0.3)
    r.command(0.0, (1.0, 0.0))
    for k in range(100):
        r.step(0.01 * k, 0.01)
    assert r.stopped and r.x[0] == pytest.approx(0.31)  # moved until the watchdog, then stood


def test_the_sensor_sees_the_robots_in_range_relative_to_the_robot():
    s = load("paper-experiment-circle", ["safety.sensing_range=0.5", "safety.distance=0.1"])
    fleet = Fleet(s)
    poses = [((0.0, 0.0), 0.1), ((0.3, 0.4), 0.2), ((1.0, 0.0), 0.3), ((0.0, -0.2), 0.4), ((5.0, 5.0), 0.5)]
    assert fleet.sensed(0, poses) == [[0.3, 0.4, 0.2], [0.0, -0.2, 0.4]]
