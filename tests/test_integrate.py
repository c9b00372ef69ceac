"""The integrators: order, stability on the stiff coupling, and exactness on the path."""

import itertools
import math

import numpy as np
import pytest

from dgvf.core.backend import SCALAR
from dgvf.core.curves import Circle, ExpressionCurve, Lissajous, Polynomial
from dgvf.core.expressions import Expression1D
from dgvf.core.integrate import Stepper, dopri_step, make_stepper, split_step
from dgvf.core.models import Dynamics, SingleIntegrator, Unicycle

ENCLOSING_G = ExpressionCurve(Expression1D("10*sin(s)*atan(s)"), Expression1D("0"),
                              Expression1D("10*cos(s)"))


def si(k=1.0):
    return Dynamics(3, SingleIntegrator(), (Circle(30.0), ENCLOSING_G), (k, k, k), (0.0, 0.0),
                    (3.0, 3.0))


def split(dyn, t, y, h):
    """One split ROS2 step of a lone robot (no neighbours)."""
    return split_step(t, y, h, lambda t, y, dt: dyn.transport(y, dt, None, SCALAR),
                      lambda t, y: dyn.relaxation_rates(y, (0.0,) * dyn.m, None, SCALAR),
                      lambda y, fld, a: dyn.solver(fld, 0.0, a, SCALAR))


def run_fixed(dyn, y0, h, T, method):
    y, t = y0, 0.0
    for _ in range(round(T / h)):
        if method == "split":
            y = split(dyn, t, y, h)[0]
        else:
            y = dopri_step(t, y, h, lambda t, y: dyn.rates(y, (0.0,) * dyn.m, None, SCALAR))[0]
        t += h
    return np.array(y)


def near_path(dyn, w1=0.3, w2=1.2, off=(0.5, -0.3, 0.2), w3=0.7):
    w = (w1, w2, w3)[:dyn.m]
    pos = [c.jet(wk, SCALAR)[0] for c, wk in zip(dyn.curves, w, strict=True)]
    return (*(sum(p[j] for p in pos) + off[j] for j in range(3)), 0.0, *w)


@pytest.mark.parametrize("method, order, hs, T", [
    ("split", 2, [1e-4, 5e-5, 2.5e-5], 0.02),
    ("dopri", 5, [0.002, 0.001, 0.0005], 0.2),
])
def test_observed_order(method, order, hs, T):
    """Global error ratio when halving h, in the asymptotic regime h k (1 + |f'|^2 + |g'|^2) << 1.

    (With h lambda ~ 4 the split step shows order ~1.3 on this problem: the usual order reduction
    of stiff solvers, harmless here because on the path nothing is left to integrate.)"""
    dyn = si()
    y0 = near_path(dyn)
    ref = run_fixed(dyn, y0, hs[-1] / 8, T, method)
    errs = [np.abs(run_fixed(dyn, y0, h, T, method) - ref).max() for h in hs]
    rates = [math.log2(a / b) for a, b in itertools.pairwise(errs)]
    assert rates[-1] > order - 0.3, (errs, rates)


def test_split_step_is_stable_far_beyond_the_explicit_limit():
    """h k (1 + |f'|^2 + |g'|^2) ~ 100: explicit Euler diverges, the split ROS2 step converges."""
    dyn = si()
    y = near_path(dyn, off=(5.0, -4.0, 3.0))
    for _ in range(400):
        y = split(dyn, 0.0, y, 0.1)[0]
    assert math.hypot(*dyn.field(y, None, SCALAR).phi) < 1e-6


def test_on_the_path_a_step_of_any_size_keeps_phi_zero():
    dyn = si()
    y = near_path(dyn, off=(0.0, 0.0, 0.0))
    for h in (0.001, 0.05, 0.5):
        y_new, est, _, _ = split(dyn, 0.0, y, h)
        assert math.hypot(*dyn.field(y_new, None, SCALAR).phi) < 1e-12
        assert y_new[4] == pytest.approx(y[4] + 3.0 * h)
        assert y_new[5] == pytest.approx(y[5] + 3.0 * h)
        assert max(abs(e) for e in est) < 1e-12


WAVE = Lissajous((0.0, 0.0, 3.0), (0.0, 0.0, 1.0))  # a vertical wave (0, 0, 3 sin s)


@pytest.mark.parametrize("model, m", [
    ("single_integrator", 2), ("unicycle", 2), ("single_integrator", 3), ("unicycle", 3)])
def test_adaptive_stepper_matches_a_tight_reference(model, m):
    """From 20 m off the path, the adaptive run ends where a fixed tiny-step run ends."""
    if model == "unicycle":
        n = 2 if m == 2 else 3
        curves = (Polynomial((0.0, 1.0), (0.0, 0.0, 0.01)), Circle(28.0), WAVE)[:m]
        dyn = Dynamics(n, Unicycle(k_theta=10.0), curves, (1.0,) * n, (0.0,) * m,
                       (3.0, 2.0, 1.5)[:m])
        y0 = (5.0, 3.0, 0.7, 0.0, 0.0) if m == 2 else (5.0, 3.0, 1.0, 0.7, 0.0, 0.0, 0.0)
    else:
        dyn = si() if m == 2 else Dynamics(3, SingleIntegrator(), (Circle(30.0), ENCLOSING_G, WAVE),
                                           (1.0,) * 3, (0.0,) * 3, (3.0, 3.0, 1.5))
        y0 = near_path(dyn, off=(12.0, -10.0, 11.0))
    stepper = make_stepper(
        model == "single_integrator", lambda t, y, dt: dyn.transport(y, dt, None, SCALAR),
        lambda t, y: (dyn.relaxation_rates if model == "single_integrator" else dyn.rates)(
            y, (0.0,) * m, None, SCALAR),
        lambda y, fld, a: dyn.solver(fld, 0.0, a, SCALAR),
        lambda y, est, fld: dyn.step_error(y, est, fld, 1e-8, 1e-4, SCALAR), h=1e-3, h_max=0.05)
    y = stepper.advance(0.0, y0, 6.0)
    ref = run_fixed(dyn, y0, 5e-4, 6.0, "dopri")   # 5e-4 and 2e-4 agree to 6e-7 here
    assert math.hypot(*dyn.field(tuple(ref), None, SCALAR).phi) < 0.05
    phi = math.hypot(*dyn.field(y, None, SCALAR).phi)
    phi_ref = math.hypot(*dyn.field(tuple(ref), None, SCALAR).phi)
    assert abs(phi - phi_ref) < 1e-3 * (1 + phi_ref)
    assert np.abs(np.array(y[:2]) - ref[:2]).max() < 1e-2


def test_dormand_prince_reuses_its_last_stage_and_changes_nothing():
    """First same as last: 6 evaluations per attempt instead of 7 (a retried step starts where
    the refused one did), bit for bit the same steps; a new advance() evaluates afresh, since
    the right-hand side may have changed between calls (target samples, neighbour values)."""
    calls = [0]
    bias = [0.0]

    def rates(t, y):
        calls[0] += 1
        return tuple(-3.0 * yi + math.sin(5.0 * t) + bias[0] for yi in y), None

    def error(y_ref, est, aux):
        return max(abs(e) for e in est) / 1e-9

    plain = Stepper(lambda t, y, dt: dopri_step(t, y, dt, rates), error, order=4, h=0.1, h_max=0.5)
    y_plain = plain.advance(0.0, (1.0, -2.0), 3.0)
    attempts, plain_calls = plain.steps + plain.rejected, calls[0]
    assert plain.rejected > 0 and plain_calls == 7 * attempts
    calls[0] = 0
    fsal = make_stepper(False, None, rates, None, error, h=0.1, h_max=0.5)
    y_fsal = fsal.advance(0.0, (1.0, -2.0), 3.0)
    assert y_fsal == y_plain and (fsal.steps, fsal.rejected) == (plain.steps, plain.rejected)
    assert calls[0] == 6 * attempts + 1
    bias[0] = 1.0   # the world changed between two calls: the next steps must see it
    done = plain.steps + plain.rejected
    calls[0] = 0
    y_plain = plain.advance(3.0, y_plain, 4.0)
    attempts = plain.steps + plain.rejected - done
    calls[0] = 0
    assert fsal.advance(3.0, y_fsal, 4.0) == y_plain and calls[0] == 6 * attempts + 1
