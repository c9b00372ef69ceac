"""The robot process's fused step equals the generic split step (dgvf.core.integrate.split_step),
for m = 2, 3, 4 behaviours, with and without a pinned target."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dgvf.core.backend import SCALAR
from dgvf.core.curves import Circle, ExpressionCurve, Lissajous, Sine, Star
from dgvf.core.expressions import Expression1D
from dgvf.core.field import coordination
from dgvf.core.integrate import split_step
from dgvf.core.models import Dynamics, SingleIntegrator
from dgvf.core.scalar_step import ScalarSplitStep

G3 = ExpressionCurve(Expression1D("10*sin(s)*atan(s)"), Expression1D("0"),
                     Expression1D("10*cos(s)"))
#: behaviours 3 and 4 in 3D (a vertical wave, a tilted ellipse) and in 2D
EXTRA = {3: (Lissajous((0.0, 0.0, 2.0), (0.0, 0.0, 1.0)),
             Lissajous((0.5, 0.2, 0.3), (1.0, 2.0, 1.0))),
         2: (Lissajous((0.3, 0.6, 0.0), (2.0, 1.0, 0.0)), Circle(0.4))}
f = st.floats(-3, 3, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(n=st.sampled_from([2, 3]), m=st.sampled_from([2, 3, 4]), tracking=st.booleans(),
       ff=st.booleans(), pinned=st.booleans(), x=st.lists(f, min_size=3, max_size=3),
       w=st.lists(f, min_size=4, max_size=4),
       nb=st.lists(st.lists(f, min_size=8, max_size=8), min_size=0, max_size=4),
       h=st.sampled_from([1e-3, 0.01, 0.05]), k=st.floats(0.3, 3), kc=st.floats(0.0, 5.0),
       legacy=st.booleans())
def test_fused_step_equals_the_generic_step(n, m, tracking, ff, pinned, x, w, nb, h, k, kc, legacy):
    g = G3 if n == 3 else Star(1.5, 0.2, 3.0)
    fcurve = None if tracking else (Circle(4.0) if n == 3 else Sine(2.0, 30.0))
    curves = (fcurve, g, *EXTRA[n])[:m]
    kcs = (kc, 0.5 * kc, 1.5 * kc, 0.2)[:m]
    dyn = Dynamics(n, SingleIntegrator(), curves, (k,) * n, kcs, (1.3, -0.7, 2.1, 0.4)[:m],
                   target_feed_forward=ff and tracking)
    ref = (0.4, -1.1, 0.3, 2.0)[:m]
    t = 2.0
    y = (*x[:n], 0.25, *w[:m])
    p_hat, v_hat = (0.3, -0.2, 0.1)[:n], (0.05, 0.02, -0.01)[:n]
    target = (lambda tt: (p_hat, v_hat)) if tracking else None
    leader = (lambda tt: 0.7 + 1.3 * tt) if pinned else None
    kc_leader = 1.7 if pinned else 0.0
    # neighbours: (w_k,j, w*_k,j) pairs already predicted to the midpoint, for k = 1..m
    d = len(nb)
    S = tuple(sum(v[2 * q] - v[2 * q + 1] for v in nb) for q in range(m))
    fused = ScalarSplitStep(dyn, ref, 1e-6, 1e-2, leader_gain=kc_leader)
    fused.neighbours = (lambda tt: (d, *S)) if legacy and m == 2 else (lambda tt: (d, S))
    fused.target = target
    fused.leader = leader
    yf, estf, ymf, errf = fused(t, y, h)

    def rates(tt, yy):
        c = tuple(coordination(yy[n + 1 + q], ref[q], [(v[2 * q], v[2 * q + 1]) for v in nb],
                               kcs[q], leader=leader(tt) if (pinned and q == 0) else None,
                               kc_leader=kc_leader)
                  for q in range(m))
        return dyn.relaxation_rates(yy, c, target(tt) if target else None, SCALAR)

    yg, estg, ymid, fld = split_step(
        t, y, h, lambda tt, yy, dt: dyn.transport(yy, dt, target(tt) if target else None, SCALAR),
        rates, lambda yy, fl, a: dyn.solver(fl, d, a, SCALAR,
                                            leader_gain=kc_leader if pinned else None))
    errg = dyn.step_error(ymid, estg, fld, 1e-6, 1e-2, SCALAR)
    scale = 1 + max(abs(v) for v in yg)
    assert len(yf) == len(yg) == n + 1 + m
    assert np.allclose(yf, yg, rtol=1e-11, atol=1e-11 * scale)
    assert np.allclose(ymf, ymid, rtol=1e-12, atol=1e-12 * scale)
    assert np.allclose(estf, estg, rtol=1e-9, atol=1e-12 * scale)
    assert errf == pytest.approx(errg, rel=1e-6, abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(n=st.sampled_from([2, 3]), m=st.sampled_from([2, 3, 4]), tracking=st.booleans(),
       ff=st.booleans(), pinned=st.booleans(), x=st.lists(f, min_size=3, max_size=3),
       w=st.lists(f, min_size=4, max_size=4),
       nb=st.lists(st.lists(f, min_size=8, max_size=8), min_size=0, max_size=4),
       k=st.floats(0.3, 3), kc=st.floats(0.0, 5.0))
def test_fused_rates_equal_the_models_rates(n, m, tracking, ff, pinned, x, w, nb, k, kc):
    """The telemetry's derivative without a Field: Dynamics.rates with the same coordination."""
    g = G3 if n == 3 else Star(1.5, 0.2, 3.0)
    fcurve = None if tracking else (Circle(4.0) if n == 3 else Sine(2.0, 30.0))
    kcs = (kc, 0.5 * kc, 1.5 * kc, 0.2)[:m]
    dyn = Dynamics(n, SingleIntegrator(), (fcurve, g, *EXTRA[n])[:m], (k,) * n, kcs,
                   (1.3, -0.7, 2.1, 0.4)[:m], target_feed_forward=ff and tracking)
    ref = (0.4, -1.1, 0.3, 2.0)[:m]
    y = (*x[:n], 0.25, *w[:m])
    target = ((0.3, -0.2, 0.1)[:n], (0.05, 0.02, -0.01)[:n]) if tracking else None
    leader = (lambda tt: 0.7 + 1.3 * tt) if pinned else None
    fused = ScalarSplitStep(dyn, ref, 1e-6, 1e-2, leader_gain=1.7 if pinned else 0.0)
    S = tuple(sum(v[2 * q] - v[2 * q + 1] for v in nb) for q in range(m))
    fused.neighbours = lambda tt: (len(nb), S)
    fused.target = (lambda tt: target) if tracking else None
    fused.leader = leader
    c = tuple(coordination(y[n + 1 + q], ref[q], [(v[2 * q], v[2 * q + 1]) for v in nb], kcs[q],
                           leader=leader(2.0) if (pinned and q == 0) else None, kc_leader=1.7)
              for q in range(m))
    expected = dyn.rates(y, c, target, SCALAR)[0]
    got = fused.rates(2.0, y)
    assert len(got) == len(expected) == n + 1 + m
    assert np.allclose(got, expected, rtol=1e-12, atol=1e-12 * (1 + max(map(abs, expected))))


def test_the_references_must_match_the_behaviours():
    dyn = Dynamics(2, SingleIntegrator(), (Circle(1.0), Circle(2.0), Circle(3.0)), (1.0, 1.0),
                   (1.0,) * 3, (0.0,) * 3)
    with pytest.raises(ValueError, match="2 reference offsets for 3 virtual coordinates"):
        ScalarSplitStep(dyn, (0.0, 0.0), 1e-6, 1e-2)


def test_a_robot_process_path_never_imports_numpy():
    """Scenario, the robot's dynamics, its coordination and the fused step, with m = 3 and a
    pinned target: floats only (dgvf.core.backend.SCALAR)."""
    import subprocess
    import sys

    code = ("import sys\n"
            "from dgvf.core.field import coordination\n"
            "from dgvf.core.scalar_step import ScalarSplitStep\n"
            "from dgvf.core.scenario import load\n"
            "s = load('enclosing-wave')\n"
            "step = ScalarSplitStep(s.robot_dynamics(3), s.references(3), 1e-6, 1e-2,\n"
            "                       leader_gain=s.leader_gain(3))\n"
            "step.neighbours = lambda t: (2, (0.1, 0.2, 0.3))\n"
            "step.leader = s.leader.parameter\n"
            "y = step(0.0, s.initial_state(3), 0.01)[0]\n"
            "c = coordination(y[4], 0.0, [(0.3, 0.1)], 5.0, leader=0.2, kc_leader=5.0)\n"
            "print(len(y), 'numpy' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["7", "False"]
