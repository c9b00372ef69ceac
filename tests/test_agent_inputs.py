"""No sequence of input messages, of any content, ends an agent or moves its state out of bounds.

A real `Agent` (its admission, neighbour table, estimator, guarded closed loop) is driven tick by
tick without a network: hypothesis chooses what arrives between ticks, from random bytes to
well-formed messages with extreme, plausible or inconsistent values.
"""

from __future__ import annotations

import math
import os

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dgvf.agent.main import Agent
from dgvf.core.safety import horizon
from dgvf.core.scenario import load
from dgvf.runtime import protocol as P

#: sequences per scenario (bench/fuzz.py runs more)
EXAMPLES = int(os.environ.get("DGVF_AGENT_FUZZ_EXAMPLES", "15"))
WALL0 = 1.7e9
SENSED_EVERY = 4   # ticks between two views of the sensor (its rate is below the tick rate)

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
    """What arrives before each tick: up to four messages on the agent's own keys, and for an
    external plant now and then a pose of its robot and a view of its sensor (which sees at its
    own, lower rate). A sequence stays well inside hypothesis's entropy budget (BUFFER_SIZE
    choices): over it, an example is thrown away and drawn again, which is what made this test
    take seconds per sequence."""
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
            if draw(st.booleans()):
                msgs.append(("robot_pose", None, draw(robot_pose(agent.i, t, n))))
            if k % SENSED_EVERY == 0:
                msgs.append(("sensed", None, draw(sensed(agent.i, t, n))))
        out.append(msgs)
    return out


def drive(agent: Agent, draw, ticks: int) -> None:
    plan = draw(arrivals(agent, ticks))
    agent.start(WALL0, 0)
    s = agent.s
    y = s.initial_state(agent.i)
    for k, msgs in enumerate(plan):
        t = k * agent.period
        now = WALL0 + t
        if agent.robot is not None:  # a fresh pose from the robot's plant too, so that the agent runs
            agent.robot.accept_pose(P.encode(P.RobotPose(P.VERSION, agent.i, 7, k + 1, t, now, list(y[:s.n]),
                                                         y[s.n])), now, t)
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
    values = st.one_of(plausible, number)
    others = draw(st.lists(st.lists(values, min_size=size, max_size=size), max_size=3))
    own = draw(st.one_of(st.just([]), st.lists(values, min_size=n + 2, max_size=n + 2)))   # the robot itself
    return P.encode(P.Sensed(P.VERSION, i, draw(counter), draw(st.one_of(st.just(t), number)), WALL0 + t, others,
                             own))


SCENARIOS = [("paper-experiment-circle", []), ("paper-enclosing", []),
             ("paper-experiment-circle", ["plant.kind=external", "safety.distance=0.05"]),
             ("enclosing-wave", ["plant.kind=external", "safety.distance=0.5"]),
             ("paper-formation", ["plant.kind=external", "safety.distance=0.5"])]   # single integrators, 3D


@pytest.mark.parametrize("scenario, overrides", SCENARIOS)
def test_no_input_ends_an_agent_or_moves_it_out_of_bounds(scenario, overrides):
    s = load(scenario, overrides)

    @settings(max_examples=EXAMPLES, deadline=None, database=None)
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
    state = P.Validator().state(agent.state_payload(0, 0.0, 0.0), 0, 2, 2)
    assert state.holding
    agent.loop.target = good
    agent.tick(1, agent.period, WALL0 + agent.period)
    assert not agent.loop.holding and agent.loop.y != before


@pytest.mark.parametrize("scenario", ["paper-formation", "paper-experiment-circle"])
def test_a_robot_moving_with_the_agent_does_not_hold_it_back_when_the_sensor_gives_velocities(scenario):
    """A robot sensed just ahead, moving exactly as this one does: from positions alone the filter
    must slow this robot down; with both robots' velocities (2n + 2 numbers each, and its own) it
    leaves the command alone. Single integrators in 3D, unicycles in 2D."""
    s = load(scenario, ["plant.kind=external", "safety.distance=0.05", "safety.sensing_range=5"])
    n, y = s.n, s.initial_state(1)
    la = s.spec.safety.lookahead if not s.robot_dynamics(1).model.exact_transport else 0.0

    def command(sensed: list, own: list, scenario=s) -> tuple:
        agent = Agent(scenario, 1, 1.0)
        if agent.estimator is not None:
            agent.estimator.update(0.0, s.target_motion.position(0.0))
        agent.start(WALL0, 0)
        ticks = round(1.5 * s.spec.network.neighbour_timeout * s.spec.network.rate_hz)  # past the join
        for k in range(ticks):
            t = k * agent.period
            agent.robot.accept_pose(P.encode(P.RobotPose(P.VERSION, 1, 7, k + 1, t, WALL0 + t, list(y[:n]), y[n])),
                                    WALL0 + t, t)
            agent.robot.accept_sensed(P.encode(P.Sensed(P.VERSION, 1, k, t, WALL0 + t, sensed, own)), t)
            agent.tick(k, t, WALL0 + t)
        return agent.robot.history[-1][1], agent.robot.filtered

    free, filtered = command([], [])
    assert filtered == 0 and any(abs(c) > 1e-3 for c in free)
    if s.robot_dynamics(1).model.exact_transport:   # single integrator: the velocity is the command
        velocity, theta, omega = list(free), 0.0, 0.0
    else:                                           # unicycle (v, omega) at heading y[n]
        theta, omega = y[n], free[1]
        velocity = [free[0] * math.cos(theta), free[0] * math.sin(theta)]
    speed = math.sqrt(sum(c * c for c in velocity))
    # the other robot's centre ahead of ours along our motion, same heading, with room for either
    # robot to stop within the nominal horizon (closer, the pair shares from rest: tests/test_safety.py)
    spec = s.spec
    tau = horizon(1.0 / spec.safety.sensed_rate_hz, spec.plant.latency_ms / 1000.0, 1.0 / spec.network.rate_hz)
    gap = spec.safety.distance + 2 * la + 1.5 * tau * speed
    ahead = [gap * c / speed for c in velocity] + [0.0] * (n - len(velocity))
    entry = [*ahead, theta]
    held, changed = command([entry], [])
    assert changed > 0 and math.dist(held, free) > 1e-3, (held, free)
    kept, changed = command([[*entry, *velocity, omega]], [theta, *velocity, omega])
    assert math.dist(kept, free) < 1e-6 * (1 + speed), (kept, free)
    # velocities of the others without our own from the same sensor: from rest, as without
    alone, _ = command([[*entry, *velocity, omega]], [])
    assert alone == pytest.approx(held)
    # and the scenario can keep the rows from rest
    resting = load(scenario, ["plant.kind=external", "safety.distance=0.05", "safety.sensing_range=5",
                              "safety.share_motion=false"])
    assert command([[*entry, *velocity, omega]], [theta, *velocity, omega], resting)[0] == pytest.approx(held)
