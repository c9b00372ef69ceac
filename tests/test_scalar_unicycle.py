"""The robot process's fused unicycle derivative equals the model's (Dynamics.rates with
Unicycle.motion), and a Dormand-Prince step on it equals one on the model's, for m = 2, 3, 4,
in 2D and 3D, both heading laws, with and without limits, a tracked target and a pinned target."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dgvf.core.backend import SCALAR
from dgvf.core.curves import Circle, Lissajous, Sine, Star
from dgvf.core.field import coordination
from dgvf.core.integrate import dopri_step
from dgvf.core.models import Dynamics, SingleIntegrator, Unicycle
from dgvf.core.scalar_unicycle import ScalarUnicycleRates

#: behaviours 3 and 4 in 3D and in 2D
EXTRA = {3: (Lissajous((0.0, 0.0, 2.0), (0.0, 0.0, 1.0)), Lissajous((0.5, 0.2, 0.3), (1.0, 2.0, 1.0))),
         2: (Lissajous((0.3, 0.6, 0.0), (2.0, 1.0, 0.0)), Circle(0.4))}
f = st.floats(-3, 3, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(n=st.sampled_from([2, 3]), m=st.sampled_from([2, 3, 4]), tracking=st.booleans(), ff=st.booleans(),
       pinned=st.booleans(), law=st.sampled_from(["proportional", "feed_forward"]), limited=st.booleans(),
       x=st.lists(f, min_size=3, max_size=3), theta=st.floats(-7, 7), w=st.lists(f, min_size=4, max_size=4),
       nb=st.lists(st.lists(f, min_size=8, max_size=8), min_size=0, max_size=4),
       k=st.floats(0.3, 3), kc=st.floats(0.0, 5.0))
def test_the_fused_derivative_and_its_dormand_prince_step_equal_the_models(
        n, m, tracking, ff, pinned, law, limited, x, theta, w, nb, k, kc):
    g = Circle(2.5) if n == 3 else Star(1.5, 0.2, 3.0)
    fcurve = None if tracking else (Lissajous((1.0, 0.5, 0.8), (1.0, 2.0, 1.0)) if n == 3 else Sine(2.0, 3.0))
    kcs = (kc, 0.5 * kc, 1.5 * kc, 0.2)[:m]
    limits = dict(v_max=1.5, omega_max=2.0, climb_max=0.3) if limited else {}
    dyn = Dynamics(n, Unicycle(k_theta=4.0, heading_law=law, **limits), (fcurve, g, *EXTRA[n])[:m], (k,) * n,
                   kcs, (1.3, -0.7, 2.1, 0.4)[:m], target_feed_forward=ff and tracking)
    ref = (0.4, -1.1, 0.3, 2.0)[:m]
    y = (*x[:n], theta, *w[:m])
    target = ((0.3, -0.2, 0.1)[:n], (0.05, 0.02, -0.01)[:n]) if tracking else None
    leader = (lambda tt: 0.7 + 1.3 * tt) if pinned else None
    fused = ScalarUnicycleRates(dyn, ref, leader_gain=1.7 if pinned else 0.0)
    S = tuple(sum(v[2 * q] - v[2 * q + 1] for v in nb) for q in range(m))
    fused.neighbours = lambda tt: (len(nb), S)
    fused.target = (lambda tt: target) if tracking else None
    fused.leader = leader

    def rates(tt, yy):
        c = tuple(coordination(yy[n + 1 + q], ref[q], [(v[2 * q], v[2 * q + 1]) for v in nb], kcs[q],
                               leader=leader(tt) if (pinned and q == 0) else None, kc_leader=1.7)
                  for q in range(m))
        return dyn.rates(yy, c, target, SCALAR)

    expected, fld = rates(2.0, y)
    got, fld_fused = fused(2.0, y)
    assert len(got) == len(expected) == n + 1 + m
    scale = 1 + max(map(abs, expected))
    assert np.allclose(got, expected, rtol=1e-12, atol=1e-12 * scale)
    for a, b in zip(fld_fused, fld, strict=True):  # the field the error norm reads
        assert np.allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float), rtol=1e-12, atol=1e-12)
    step_fused = dopri_step(2.0, y, 0.01, fused)
    step_model = dopri_step(2.0, y, 0.01, rates)
    assert np.allclose(step_fused[0], step_model[0], rtol=1e-11, atol=1e-11 * scale)
    assert np.allclose(step_fused[1], step_model[1], rtol=1e-8, atol=1e-12 * scale)


def test_it_is_for_unicycles_with_one_offset_per_behaviour():
    si = Dynamics(2, SingleIntegrator(), (Circle(1.0), Circle(2.0)), (1.0, 1.0), (1.0, 1.0), (0.0, 0.0))
    with pytest.raises(ValueError, match="for unicycles"):
        ScalarUnicycleRates(si, (0.0, 0.0))
    uni = Dynamics(2, Unicycle(), (Circle(1.0), Circle(2.0), Circle(3.0)), (1.0, 1.0), (1.0,) * 3, (0.0,) * 3)
    with pytest.raises(ValueError, match="2 reference offsets for 3 virtual coordinates"):
        ScalarUnicycleRates(uni, (0.0, 0.0))


def test_a_unicycle_agent_integrates_with_the_fused_derivative():
    """paper-experiment-circle's robot process: its loop steps on the fused form, and its state
    after a second equals the model's integration of the same run to the step's tolerance."""
    from dgvf.agent.loop import ClosedLoop
    from dgvf.core.scenario import load

    s = load("paper-experiment-circle")

    class Table:   # two silent neighbours: no coordination terms
        active = 0

        def sums_at(self, t):
            return 0, (0.0,) * s.m

    target = lambda t: (tuple(s.target_motion.position(t)), None)  # noqa: E731
    loop = ClosedLoop(s, 1, Table(), target=target)
    assert isinstance(loop.stepper.step.rates, ScalarUnicycleRates)
    y0 = loop.y
    loop.advance(0.0, 1.0)
    dyn = s.robot_dynamics(1)
    y, t, h = y0, 0.0, 1e-3
    while t < 1.0 - 1e-12:
        y = dopri_step(t, y, h, lambda tt, yy: dyn.rates(yy, (0.0,) * s.m, target(tt), SCALAR))[0]
        t += h
    assert loop.y == pytest.approx(y, abs=1e-4)
    assert math.dist(loop.y[:2], y0[:2]) > 0.1   # it moved
