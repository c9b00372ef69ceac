"""The unicycle: the feed-forward term is theta_d', and it removes the proportional law's lag."""

import math

import pytest

from dgvf.core.backend import SCALAR
from dgvf.core.curves import Circle, Constant, Lissajous, Polynomial
from dgvf.core.integrate import dopri_step
from dgvf.core.models import Dynamics, SingleIntegrator, Unicycle


@pytest.mark.parametrize("m", [2, 3])
def test_feed_forward_term_is_the_rate_of_the_desired_heading(m):
    """theta' - k_theta e = theta_d', by finite differences along the motion (any m: a third
    behaviour, here a vertical wave, enters through its own w3')."""
    curves = (Polynomial((0.0, 1.0), (0.0, 0.0, 0.01)), Circle(28.0),
              Lissajous((2.0, 0.0, 3.0), (1.0, 0.0, 1.0)))[:m]
    for n in (2, 3):
        if n == 2 and m == 3:
            curves = (*curves[:2], Lissajous((2.0, 1.0, 0.0), (1.0, 2.0, 0.0)))
        dyn = Dynamics(n, Unicycle(k_theta=10.0, heading_law="feed_forward"), curves, (1.0,) * n,
                       (0.0,) * m, (3.0, 2.0, 1.3)[:m])
        y = ((5.0, 3.0, 0.7) if n == 2 else (5.0, 3.0, 0.5, 0.7)) + (0.2, 0.4, -0.3)[:m]
        F, _ = dyn.rates(y, (0.0,) * m, None, SCALAR)

        def theta_d(state, dyn=dyn):
            c = dyn.field(state, None, SCALAR).chi_x
            return math.atan2(c[1], c[0])

        h = 1e-6
        plus = tuple(a + h * b for a, b in zip(y, F, strict=True))
        minus = tuple(a - h * b for a, b in zip(y, F, strict=True))
        numeric = (theta_d(plus) - theta_d(minus)) / (2 * h)
        e = math.atan2(math.sin(theta_d(y) - y[n]), math.cos(theta_d(y) - y[n]))
        assert F[n] - 10.0 * e == pytest.approx(numeric, rel=1e-5)


def run(dyn, y, T, h=1e-3):
    t = 0.0
    while t < T - 1e-9:
        y = dopri_step(t, y, h, lambda t, y: dyn.rates(y, (0.0, 0.0), None, SCALAR))[0]
        t += h
    return y


def test_proportional_law_lags_on_a_fast_orbit_and_feed_forward_does_not():
    errors = {}
    for law in ("proportional", "feed_forward"):
        dyn = Dynamics(2, Unicycle(k_theta=5.0, heading_law=law), (Constant((0.0, 0.0, 0.0)),
                       Circle(10.0)), (1.0, 1.0), (0.0, 0.0), (0.0, 1.0))
        y = run(dyn, (10.5, 0.0, math.pi / 2, 0.0, 0.0), 30.0)
        errors[law] = math.hypot(*dyn.field(y, None, SCALAR).phi)
    # A 1 rad/s turn with k_theta = 5: a steady heading lag of ~0.2 rad, a sizeable path error.
    assert errors["proportional"] > 0.5
    assert errors["feed_forward"] < 1e-4


def test_speed_saturation():
    dyn = Dynamics(2, SingleIntegrator(v_max=2.0), (Constant((0.0, 0.0, 0.0)), Circle(10.0)),
                   (1.0, 1.0), (0.0, 0.0), (0.0, 1.0))
    F, _ = dyn.rates((50.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0), None, SCALAR)
    assert math.hypot(F[0], F[1]) == pytest.approx(2.0)
    uni = Dynamics(2, Unicycle(v_max=1.0, omega_max=0.5), (Constant((0.0, 0.0, 0.0)), Circle(10.0)),
                   (1.0, 1.0), (0.0, 0.0), (0.0, 1.0))
    F, _ = uni.rates((50.0, 0.0, 3.0, 0.0, 0.0), (0.0, 0.0), None, SCALAR)
    assert math.hypot(F[0], F[1]) == pytest.approx(1.0) and abs(F[2]) == pytest.approx(0.5)
