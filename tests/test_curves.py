"""Every curve family's derivatives against finite differences, on both backends."""

import math

import numpy as np
import pytest

from dgvf.core import curves as cv
from dgvf.core.backend import SCALAR, array_backend
from dgvf.core.expressions import Expression1D

FAMILIES = {
    "constant": cv.Constant((1.0, -2.0, 0.5)),
    "line": cv.Line((1.0, 2.0, -0.5), (0.1, 0.2, 0.3)),
    "sine": cv.Sine(5.0, 100.0, 0.3),
    "polynomial": cv.Polynomial((0.0, 1.0), (0.0, 0.0, 0.01), (1.0, -0.5, 0.2, 0.03)),
    "circle": cv.Circle(28.0),
    "ellipse": cv.Ellipse(3.0, 1.0),
    "star": cv.Star(0.24, 0.2, 4.0),
    "polar-expression": cv.Polar(cv.RadiusExpression(Expression1D("8*(1 + 0.4*sin(2*s) + 0.2*cos(3*s))"))),
    "rose": cv.Polar(cv.RoseRadius(2.0, 3.0)),
    "limacon": cv.Polar(cv.LimaconRadius(1.0, 1.5)),
    "lissajous-3d": cv.Lissajous((1.0, 2.0, 0.5), (3.0, 2.0, 1.0), (0.1, 0.0, 0.7)),
    "expression-3d": cv.ExpressionCurve(Expression1D("10*sin(s)*atan(s)"), Expression1D("0"),
                                        Expression1D("10*cos(s)")),
    "expression-2d": cv.ExpressionCurve(Expression1D("20*(cos(s) + 0.1*sin(3*s))"),
                                        Expression1D("20*(sin(s) + 0.1*cos(3*s))"), Expression1D("0")),
    "transformed": cv.Transformed(cv.Star(1.0, 0.3, 3.0), cv.rotation_matrix(0.4, -0.3, 0.2), 1.7,
                                  (1.0, 2.0, 3.0)),
}


@pytest.mark.parametrize("name", sorted(FAMILIES))
@pytest.mark.parametrize("backend", ["scalar", "array"])
def test_derivatives_match_finite_differences(name, backend):
    curve = FAMILIES[name]
    xp = SCALAR if backend == "scalar" else array_backend()
    h = 1e-5
    for s in (-2.3, -0.4, 0.0, 0.9, 3.7):
        arg = s if backend == "scalar" else np.array([s, s + 0.5])
        _p, dp, ddp = curve.jet(arg, xp)
        p_plus, dp_plus, _ = curve.jet(arg + h, xp)
        p_minus, dp_minus, _ = curve.jet(arg - h, xp)
        for j in range(3):
            fd1 = (np.asarray(p_plus[j]) - np.asarray(p_minus[j])) / (2 * h)
            fd2 = (np.asarray(dp_plus[j]) - np.asarray(dp_minus[j])) / (2 * h)
            scale = 1 + np.abs(np.asarray(dp[j])).max() + np.abs(np.asarray(ddp[j])).max()
            assert np.allclose(dp[j], fd1, atol=1e-6 * scale), (name, s, j, "first")
            assert np.allclose(ddp[j], fd2, atol=1e-6 * scale), (name, s, j, "second")


def test_paper_orbits_have_the_papers_values():
    r = FAMILIES["polar-expression"]
    s = 0.8
    radius = 8 * (1 + 0.4 * math.sin(2 * s) + 0.2 * math.cos(3 * s))
    p = r.jet(s, SCALAR)[0]
    assert p[:2] == pytest.approx((radius * math.cos(s), radius * math.sin(s)))
    star = FAMILIES["star"].jet(s, SCALAR)[0]
    assert star[:2] == pytest.approx((0.24 * (math.cos(s) + 0.2 * math.sin(4 * s)),
                                      0.24 * (math.sin(s) + 0.2 * math.cos(4 * s))))


def test_points_give_each_robot_its_own_offset():
    pts = cv.Points(((0.0, 1.0, 0.0), (2.0, 3.0, 0.0), (4.0, 5.0, 0.0)))
    xp = array_backend()
    p, dp, ddp = pts.jet(np.zeros(3), xp)
    assert np.allclose(p[0], [0, 2, 4]) and np.allclose(p[1], [1, 3, 5])
    assert pts.select(1).jet(0.3, SCALAR)[0] == (2.0, 3.0, 0.0)
    assert all(np.all(np.asarray(c) == 0) for c in dp + ddp)


def test_stacked_curves_equal_their_parts():
    xp = array_backend()
    a, b = cv.Circle(2.0), cv.Star(1.0, 0.2, 3.0)
    stacked = cv.Stacked((a, b), (2, 3))
    s = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    jet = stacked.jet(s, xp)
    ja, jb = a.jet(s[:2], xp), b.jet(s[2:], xp)
    for d in range(3):
        for j in range(3):
            assert np.allclose(jet[d][j], np.concatenate([np.broadcast_to(ja[d][j], (2,)),
                                                          np.broadcast_to(jb[d][j], (3,))]))
    assert stacked.select(3) == b
