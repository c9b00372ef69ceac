"""The robot process's fused step equals the generic split step (dgvf.core.integrate.split_step)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dgvf.core.backend import SCALAR
from dgvf.core.curves import Circle, ExpressionCurve, Sine, Star
from dgvf.core.expressions import Expression1D
from dgvf.core.field import coordination
from dgvf.core.integrate import split_step
from dgvf.core.models import Dynamics, SingleIntegrator
from dgvf.core.scalar_step import ScalarSplitStep

G3 = ExpressionCurve(Expression1D("10*sin(s)*atan(s)"), Expression1D("0"), Expression1D("10*cos(s)"))
f = st.floats(-3, 3, allow_nan=False)


@settings(max_examples=150, deadline=None)
@given(n=st.sampled_from([2, 3]), tracking=st.booleans(), ff=st.booleans(), x=st.lists(f, min_size=3, max_size=3),
       w=st.lists(f, min_size=2, max_size=2), nb=st.lists(st.tuples(f, f, f, f), min_size=0, max_size=4),
       h=st.sampled_from([1e-3, 0.01, 0.05]), k=st.floats(0.3, 3), kc=st.floats(0.0, 5.0))
def test_fused_step_equals_the_generic_step(n, tracking, ff, x, w, nb, h, k, kc):
    g = G3 if n == 3 else Star(1.5, 0.2, 3.0)
    fcurve = None if tracking else (Circle(4.0) if n == 3 else Sine(2.0, 30.0))
    dyn = Dynamics(n, SingleIntegrator(), fcurve, g, (k,) * n, kc, 0.5 * kc, 1.3, -0.7,
                   target_feed_forward=ff and tracking)
    ref = (0.4, -1.1)
    t = 2.0
    y = (*x[:n], 0.25, w[0], w[1])
    p_hat, v_hat = (0.3, -0.2, 0.1)[:n], (0.05, 0.02, -0.01)[:n]
    target = (lambda tt: (p_hat, v_hat)) if tracking else None
    # neighbours: (w1_j, ref1_j, w2_j, ref2_j) already predicted to the midpoint
    d = len(nb)
    S1 = sum(a - b for a, b, _, _ in nb)
    S2 = sum(c - e for _, _, c, e in nb)
    fused = ScalarSplitStep(dyn, ref, 1e-6, 1e-2)
    fused.neighbours = lambda tt: (d, S1, S2)
    fused.target = target
    yf, estf, _, errf = fused(t, y, h)

    def rates(tt, yy):
        c1 = coordination(yy[n + 1], ref[0], [(a, b) for a, b, _, _ in nb], kc)
        c2 = coordination(yy[n + 2], ref[1], [(c, e) for _, _, c, e in nb], 0.5 * kc)
        return dyn.relaxation_rates(yy, c1, c2, target(tt) if target else None, SCALAR)

    yg, estg, ymid, fld = split_step(t, y, h, lambda tt, yy, dt: dyn.transport(yy, dt, target(tt) if target else None, SCALAR),
                                     rates, lambda yy, fl, a: dyn.solver(fl, d, a, SCALAR))
    errg = dyn.step_error(ymid, estg, fld, 1e-6, 1e-2, SCALAR)
    scale = 1 + max(abs(v) for v in yg)
    assert np.allclose(yf, yg, rtol=1e-11, atol=1e-11 * scale)
    assert np.allclose(estf, estg, rtol=1e-9, atol=1e-12 * scale)
    assert errf == pytest.approx(errg, rel=1e-6, abs=1e-9)
