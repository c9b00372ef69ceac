"""The stand-in hardware: commands act after the actuation latency, saturated to the model's
limits, robots stop without commands, unicycles move on exact arcs, and the sensor sees the
robots in range."""

import math

import pytest

from dgvf.core.scenario import load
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


def test_the_plant_counts_late_and_superseded_commands_and_watchdog_stops():
    r = Robot(2, unicycle=False, x=[0.0, 0.0], theta=0.0, command_timeout=0.3)
    r.command(0.0, (1.0, 0.0))
    r.step(0.0, 0.04)
    r.command(0.01, (0.5, 0.0))    # stamped 0.01, arrives after the robot moved past it
    r.command(0.02, (0.2, 0.0))    # due too: only the newest acts
    r.step(0.04, 0.04)
    assert (r.late, r.superseded, r.watchdog) == (2, 1, 0) and r.u == (0.2, 0.0)   # both late, one never acted
    for k in range(2, 20):
        r.step(0.04 * k, 0.04)
    assert r.stopped and r.watchdog == 1


def test_the_sensor_sees_the_robots_in_range_relative_to_the_robot():
    s = load("paper-experiment-circle", ["safety.sensing_range=0.5", "safety.distance=0.1"])
    fleet = Fleet(s)
    poses = [((0.0, 0.0), 0.1), ((0.3, 0.4), 0.2), ((1.0, 0.0), 0.3), ((0.0, -0.2), 0.4), ((5.0, 5.0), 0.5)]
    # every robot stands (no command yet): velocity and turn rate zero
    assert fleet.sensed(0, poses) == [[0.3, 0.4, 0.2, 0.0, 0.0, 0.0], [0.0, -0.2, 0.4, 0.0, 0.0, 0.0]]
    fleet.robots[1].theta = 0.5
    fleet.robots[1].command(0.0, (0.2, 0.1))   # a unicycle: v, omega
    fleet.step(0.0, 0.01)
    v = fleet.sensed(0, poses)[0][3:]
    assert v == pytest.approx([0.2 * math.cos(fleet.robots[1].theta), 0.2 * math.sin(fleet.robots[1].theta), 0.1])
    assert fleet.own(1, poses) == [0.2, *v]   # itself, as the others see it: measured heading, velocity


def test_the_agent_predicts_its_robots_pose_from_the_commands_it_sent():
    """The agent's prediction (agent/robot.py) of a pose measured 0.2 s ago, along the commands
    sent since (30 ms latency, clipped as the robot clips them), lands where the plant put the robot."""
    from collections import Counter

    from dgvf.agent.robot import Robot as AgentRobot
    from dgvf.core.limits import derive
    from dgvf.runtime.protocol import Validator
    from dgvf.runtime.robot_io import Pose

    s = load("paper-experiment-circle", ["plant.kind=external", "plant.latency_ms=30"])
    agent = AgentRobot(s, 0, derive(s), 0.1, Validator(), Counter())
    agent.stopped = False
    plant = Robot(2, unicycle=True, x=[0.1, -0.2], theta=0.3, v_max=0.2, omega_max=4.0, latency=0.03,
                  command_timeout=0.3)

    class Field:  # what the closed loop would ask: a turning, speeding-up robot (clipped at 0.2 m/s, 4 rad/s)
        holding = True  # (its commands come from command(t), as when the loop holds)

        def command(self, t):
            return (0.1 + t, 3.0 * math.sin(5 * t) + 2.0)

    dt, measured = 1.0 / 300, None
    for step in range(300):               # 1 s; commands at 30 Hz, the plant at 300 Hz
        t = step * dt
        if step % 10 == 0:
            plant.command(t, agent.command(Field(), t, True, None))
        if step == 240:                   # the pose the motion capture reports at t = 0.8 s
            measured = Pose(t, 0.0, tuple(plant.x), plant.theta, 1, 1)
        plant.step(t, dt)
    agent.pose = measured
    x, theta = agent.predicted(1.0)
    assert math.dist(x, plant.x) < 1e-9 and theta == pytest.approx(plant.theta)
    assert math.dist(measured.p, plant.x) > 0.03          # what not predicting would cost
