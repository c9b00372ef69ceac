"""No sequence of input messages, of any content, ends an agent or moves its state out of bounds.

A real `Agent` (its admission, neighbour table, estimator, guarded closed loop) is driven tick by
tick without a network: hypothesis chooses what arrives between ticks, from random bytes to
well-formed messages with extreme, plausible or inconsistent values.
"""

from __future__ import annotations

import math
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dgvf.agent.main import Agent
from dgvf.core.scenario.build import load
from dgvf.runtime import protocol as P

EXAMPLES = int(os.environ.get("DGVF_AGENT_FUZZ_EXAMPLES", "60"))
WALL0 = 1.7e9

anything = st.floats(allow_nan=True, allow_infinity=True)
plausible = st.floats(min_value=-50.0, max_value=50.0)
huge = st.sampled_from([1e308, -1e308, 1e12, -1e6, 5e2, math.nan, math.inf, -math.inf])
number = st.one_of(anything, plausible, huge)
counter = st.one_of(st.integers(min_value=0, max_value=2**32 - 1), st.integers(min_value=-5, max_value=2**40))


@st.composite
def coord(draw, sender: int, t: float):
    return P.encode(P.Coord(P.VERSION, draw(st.sampled_from([sender, sender, sender + 1])), draw(counter),
                            draw(counter), draw(st.one_of(st.just(t), number, st.just(t + 1e6))),
                            draw(st.one_of(st.just(WALL0 + t), number)), [draw(number), draw(number)]))


@st.composite
def pose(draw, t: float, n: int):
    return P.encode(P.Pose(P.VERSION, draw(counter), draw(counter), draw(st.one_of(st.just(t), number)),
                           draw(st.one_of(st.just(WALL0 + t), number)), [draw(number) for _ in range(n)]))


@st.composite
def arrivals(draw, agent: Agent, ticks: int):
    """What arrives before each tick. One composite draw for the whole run: hypothesis keeps a
    timing entry per interactive draw, and reports over thousands of them take minutes."""
    n = agent.n
    out = []
    for k in range(ticks):
        t = k * agent.period
        msgs = []
        for _ in range(draw(st.integers(min_value=0, max_value=4))):
            kind = draw(st.sampled_from(["coord", "coord", "pose", "bytes"]))
            if kind == "bytes":
                msgs.append(("coord", 0, draw(st.binary(max_size=80))))
            elif kind == "coord":
                j = draw(st.integers(min_value=0, max_value=len(agent.links) - 1))
                msgs.append(("coord", j, draw(coord(agent.links[j].sender, t))))
            elif agent.target_admission is not None:
                msgs.append(("pose", None, draw(pose(t, n))))
        if agent.robot is not None:  # an external plant: the robot's pose and sensor
            msgs.append(("robot_pose", None, draw(robot_pose(agent.i, t, n))))
            msgs.append(("sensed", None, draw(sensed(agent.i, t, n))))
        out.append(msgs)
    return out


def drive(agent: Agent, draw, ticks: int) -> None:
    plan = draw(arrivals(agent, ticks))
    agent.start(WALL0, 0)
    for k, msgs in enumerate(plan):
        t = k * agent.period
        now = WALL0 + t
        for kind, j, payload in msgs:
            if kind == "coord":
                agent.accept(agent.links[j], payload, now, t)
            elif kind == "pose":
                agent.accept_pose(payload, now, t)
            elif kind == "robot_pose":
                agent.robot.accept_pose(payload, now, t)
            else:
                agent.robot.accept_sensed(payload, t)
        agent.tick(k, t, now)
        y = agent.loop.y
        assert all(math.isfinite(c) for c in y)
        assert agent.loop.problem(y, agent.t_state) is None, (y, agent.loop.last_problem)


@st.composite
def robot_pose(draw, i: int, t: float, n: int):
    return P.encode(P.RobotPose(P.VERSION, draw(st.sampled_from([i, i, i + 1])), draw(counter), draw(counter),
                                draw(st.one_of(st.just(t), number)), draw(st.one_of(st.just(WALL0 + t), number)),
                                [draw(number) for _ in range(n)], draw(number)))


@st.composite
def sensed(draw, i: int, t: float, n: int):
    size = draw(st.sampled_from([n + 1, 2 * n + 2]))   # positions and headings, or also velocities
    others = draw(st.lists(st.lists(number, min_size=size, max_size=size), max_size=5))
    return P.encode(P.Sensed(P.VERSION, i, draw(counter), draw(st.one_of(st.just(t), number)), WALL0 + t, others))


SCENARIOS = [("paper-experiment-circle", []), ("paper-enclosing", []),
             ("paper-experiment-circle", ["plant.kind=external", "safety.distance=0.05"]),
             ("enclosing-wave", ["plant.kind=external", "safety.distance=0.5"]),
             ("paper-formation", ["plant.kind=external", "safety.distance=0.5"])]   # single integrators, 3D


@pytest.mark.parametrize("scenario, overrides", SCENARIOS)
def test_no_input_ends_an_agent_or_moves_it_out_of_bounds(scenario, overrides):
    s = load(scenario, overrides)

    @settings(max_examples=EXAMPLES, deadline=None, database=None, suppress_health_check=list(HealthCheck))
    @given(st.data())
    def run(data):
        agent = Agent(s, 1, 1.0)
        if agent.estimator is not None:  # a tracking robot starts once it has a target position
            agent.estimator.update(0.0, s.target_motion.position(0.0))
        if agent.robot is not None:  # and an external robot once it has a pose
            y = s.initial_state(1)
            agent.robot.accept_pose(P.encode(P.RobotPose(P.VERSION, 1, 7, 0, 0.0, WALL0, list(y[:s.n]), y[s.n])),
                                    WALL0, 0.0)
        drive(agent, data.draw, ticks=40)

    run()


def test_the_guard_holds_the_last_good_state_when_a_step_fails():
    """A step that raises (here: a target estimate that is not finite) is refused, counted and
    reported; the robot holds, and moves again once its inputs are good."""
    s = load("paper-experiment-circle")
    agent = Agent(s, 0, 1.0)
    agent.estimator.update(0.0, s.target_motion.position(0.0))
    agent.start(WALL0, 0)
    good = agent.loop.target
    agent.loop.target = lambda t: ((math.nan, 0.0), (0.0, 0.0))
    before = agent.loop.y
    agent.tick(0, 0.0, WALL0)
    assert agent.loop.holding and agent.loop.y == before and agent.loop.guard_events == 1
    state = P.Validator().state(agent.state_payload(0, 0.0), 0, 2, 2)
    assert state.holding
    agent.loop.target = good
    agent.tick(1, agent.period, WALL0 + agent.period)
    assert not agent.loop.holding and agent.loop.y != before


@pytest.mark.parametrize("scenario, model", [("paper-formation", "single integrators in 3D"),
                                             ("paper-experiment-circle", "unicycles in 2D")])
def test_the_filter_acts_on_sensed_velocities(scenario, model):
    """Robots sensed all around, with their velocities (2n + 2 numbers each): the agent filters
    its command with them every tick once it runs, and the command stays finite."""
    s = load(scenario, ["plant.kind=external", "safety.distance=0.05", "safety.sensing_range=5"])
    agent = Agent(s, 1, 1.0)
    n, y = s.n, s.initial_state(1)
    if agent.estimator is not None:
        agent.estimator.update(0.0, s.target_motion.position(0.0))
    agent.start(WALL0, 0)
    around = []
    for axis in range(n):
        for sign in (1.0, -1.0):
            r = [0.0] * n
            r[axis] = 0.1 * sign
            around.append([*r, 0.0, *[0.05] * n, 0.1])   # heading, velocity, turn rate
    commands = []
    for k in range(round(2 * s.spec.network.neighbour_timeout * s.spec.network.rate_hz)):
        t = k * agent.period
        agent.robot.accept_pose(P.encode(P.RobotPose(P.VERSION, 1, 7, k + 1, t, WALL0 + t, list(y[:n]), y[n])),
                                WALL0 + t, t)
        agent.robot.accept_sensed(P.encode(P.Sensed(P.VERSION, 1, k, t, WALL0 + t, around)), t)
        out = agent.tick(k, t, WALL0 + t)
        commands.append(out.command)
    assert agent.robot.filtered > 0, model
    assert all(c is not None for c in commands)
    u = agent.robot.history[-1][1]
    assert all(math.isfinite(c) for c in u), u
