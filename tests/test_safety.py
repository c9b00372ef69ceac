"""The CBF safety filter: feasible commands pass, unsafe ones are corrected minimally, no pair ever
closes below the safety distance, and symmetric deadlocks are broken."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dgvf.core.safety import SafetyFilter, point_to_unicycle, unicycle_to_point

F = SafetyFilter(distance=0.2, gamma=2.0)


def test_a_command_away_from_everyone_is_left_alone():
    out = F((0.3, 0.0), [(-1.0, 0.0), (0.0, 2.0)])
    assert out.u == (0.3, 0.0) and out.active == 0 and out.nearest == 1.0


def test_one_constraint_is_the_projection_on_its_half_plane():
    r = (0.5, 0.0)  # a robot 0.5 m ahead; going at it at 1 m/s is too fast
    out = F((1.0, 0.3), [r])
    a, b = (-1.0, 0.0), -0.5 * 2.0 * (0.25 - 0.04)
    assert out.active == 1
    assert a[0] * out.u[0] + a[1] * out.u[1] == pytest.approx(b)     # on the boundary
    assert out.u[1] == pytest.approx(0.3)                           # the tangential part is kept


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.floats(-2, 2), st.floats(-2, 2)), min_size=1, max_size=6),
       st.tuples(st.floats(-1, 1), st.floats(-1, 1)))
def test_the_filtered_command_satisfies_every_constraint(others, u_nom):
    others = [r for r in others if math.hypot(*r) > 0.25]
    out = F(u_nom, others)
    for a, b in F.constraints(others):
        assert a[0] * out.u[0] + a[1] * out.u[1] >= b - 1e-6


def simulate_pair(f, p, q, goal_p, goal_q, steps=4000, dt=0.005, k=1.0, vmax=0.5):
    """Two single integrators driving to each other's start, both filtering."""
    closest = math.inf
    for _ in range(steps):
        def nominal(x, g):
            u = (k * (g[0] - x[0]), k * (g[1] - x[1]))
            s = math.hypot(*u)
            return u if s <= vmax else (u[0] * vmax / s, u[1] * vmax / s)
        up = f(nominal(p, goal_p), [(q[0] - p[0], q[1] - p[1])]).u
        uq = f(nominal(q, goal_q), [(p[0] - q[0], p[1] - q[1])]).u
        p = (p[0] + dt * up[0], p[1] + dt * up[1])
        q = (q[0] + dt * uq[0], q[1] + dt * uq[1])
        closest = min(closest, math.dist(p, q))
    return p, q, closest


def test_two_robots_sent_head_on_never_come_closer_than_the_distance_and_pass_each_other():
    p, q, closest = simulate_pair(F, (0.0, 0.0), (2.0, 0.0), (2.0, 0.0), (0.0, 0.0))
    assert closest >= F.distance - 1e-3
    assert math.dist(p, (2.0, 0.0)) < 0.05 and math.dist(q, (0.0, 0.0)) < 0.05  # no deadlock


def test_without_the_tie_break_a_head_on_pair_deadlocks():
    stuck = SafetyFilter(distance=0.2, gamma=2.0, sidestep=0.0)
    p, q, closest = simulate_pair(stuck, (0.0, 0.0), (2.0, 0.0), (2.0, 0.0), (0.0, 0.0))
    assert closest >= 0.2 - 1e-3 and math.dist(p, (2.0, 0.0)) > 1.0  # safe, and stuck


def test_the_unicycle_lookahead_map_is_invertible():
    for theta in (0.0, 0.7, -2.5):
        ux, uy = unicycle_to_point(0.3, -1.2, theta, 0.05)
        v, w = point_to_unicycle(ux, uy, theta, 0.05)
        assert (v, w) == pytest.approx((0.3, -1.2))
