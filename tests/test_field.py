"""Properties of the field (DESIGN.md section 1), on both backends."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dgvf.core import graph
from dgvf.core.backend import SCALAR, array_backend
from dgvf.core.curves import Circle, Ellipse, Lissajous, Polynomial, Sine, Star
from dgvf.core.field import coordination, coordination_all, guiding_field
from dgvf.core.models import Dynamics, SingleIntegrator, Unicycle

CURVES = [Circle(3.0), Ellipse(2.0, 0.5), Star(1.5, 0.2, 4.0), Sine(5.0, 100.0),
          Polynomial((0.0, 1.0), (0.0, 0.0, 0.01)), Lissajous((1.0, 2.0, 0.5), (1.0, 2.0, 3.0))]
finite = st.floats(-5, 5, allow_nan=False)
speed = st.floats(-3, 3, allow_nan=False)
gain = st.floats(0.1, 5)


def wedge(vectors):
    """Generalized cross product in R^m of m-1 vectors: component i = det[e_i, v_1 ... v_{m-1}]."""
    m = len(vectors) + 1
    out = np.zeros(m)
    for i in range(m):
        e = np.zeros(m)
        e[i] = 1.0
        out[i] = np.linalg.det(np.column_stack([e, *vectors]))
    return out


@settings(max_examples=60, deadline=None)
@given(n=st.sampled_from([2, 3]), fi=st.integers(0, 5), gi=st.integers(0, 5), w1=finite, w2=finite,
       s1=speed, s2=speed, x=st.lists(finite, min_size=3, max_size=3),
       k=st.lists(gain, min_size=3, max_size=3))
def test_reduced_field_equals_the_papers_wedge_product(n, fi, gi, w1, w2, s1, s2, x, k):
    """chi = wedge(grad phi_1..grad phi_n, lambda) - sum_j k_j phi_j grad phi_j with the paper's
    lambda = (0, ..., 0, lambda_w2, lambda_w1), lambda_w1 = (-1)^(n+2) w1*', lambda_w2 = (-1)^(n+1) w2*'."""
    f, g = CURVES[fi], CURVES[gi]
    fj, gj = f.jet(w1, SCALAR), g.jet(w2, SCALAR)
    fld = guiding_field(tuple(x[:n]), fj, gj, tuple(k[:n]), s1, s2)
    grads = []
    for j in range(n):
        v = np.zeros(n + 2)
        v[j], v[n], v[n + 1] = 1.0, -fj[1][j], -gj[1][j]
        grads.append(v)
    lam = np.zeros(n + 2)
    lam[n], lam[n + 1] = (-1) ** (n + 1) * s2, (-1) ** (n + 2) * s1
    paper = wedge([*grads, lam]) - sum(k[j] * fld.phi[j] * grads[j] for j in range(n))
    ours = np.array([*fld.chi_x, fld.chi_w1, fld.chi_w2])
    assert np.allclose(paper, ours, rtol=1e-9, atol=1e-9 * (1 + np.abs(paper).max()))


@settings(max_examples=60, deadline=None)
@given(n=st.sampled_from([2, 3]), fi=st.integers(0, 5), gi=st.integers(0, 5), w1=finite, w2=finite,
       s1=speed, s2=speed, k=st.lists(gain, min_size=3, max_size=3))
def test_on_the_manifold_the_field_is_the_feed_forward(n, fi, gi, w1, w2, s1, s2, k):
    f, g = CURVES[fi], CURVES[gi]
    fj, gj = f.jet(w1, SCALAR), g.jet(w2, SCALAR)
    x = tuple(fj[0][j] + gj[0][j] for j in range(n))  # phi = 0
    dyn = Dynamics(n, SingleIntegrator(), f, g, tuple(k[:n]), 1.0, 1.0, s1, s2)
    rates, fld = dyn.rates((*x, 0.0, w1, w2), 0.0, 0.0, None, SCALAR)  # coordination met: c = 0
    for j in range(n):
        assert rates[j] == pytest.approx(s1 * fj[1][j] + s2 * gj[1][j], abs=1e-9)
    assert rates[n + 1] == pytest.approx(s1, abs=1e-9)
    assert rates[n + 2] == pytest.approx(s2, abs=1e-9)


@settings(max_examples=80, deadline=None)
@given(n=st.sampled_from([2, 3]), fi=st.integers(0, 5), gi=st.integers(0, 5), w1=finite, w2=finite,
       s1=speed, s2=speed, k=st.lists(gain, min_size=3, max_size=3),
       x=st.lists(finite, min_size=3, max_size=3))
def test_chi_never_vanishes_for_nonzero_desired_speeds(n, fi, gi, w1, w2, s1, s2, k, x):
    if abs(s1) + abs(s2) < 1e-3:
        return
    f, g = CURVES[fi], CURVES[gi]
    fj, gj = f.jet(w1, SCALAR), g.jet(w2, SCALAR)
    kk = tuple(k[:n])
    # Any state: the whole field is nonzero.
    fld = guiding_field(tuple(x[:n]), fj, gj, kk, s1, s2)
    assert math.hypot(*fld.chi_x, fld.chi_w1, fld.chi_w2) > 0
    # The state where chi_x = 0 (K phi = w1*' f' + w2*' g'): chi_w = (I + M)(w1*', w2*'), M the Gram matrix.
    phi = [(s1 * fj[1][j] + s2 * gj[1][j]) / kk[j] for j in range(n)]
    x0 = tuple(fj[0][j] + gj[0][j] + phi[j] for j in range(n))
    fld = guiding_field(x0, fj, gj, kk, s1, s2)
    assert max(abs(c) for c in fld.chi_x) < 1e-9 * (1 + abs(s1) + abs(s2)) * 100
    U1, U2 = np.array(fj[1][:n]), np.array(gj[1][:n])
    M = np.array([[U1 @ U1, U1 @ U2], [U2 @ U1, U2 @ U2]])
    expected = (np.eye(2) + M) @ np.array([s1, s2])
    assert np.allclose([fld.chi_w1, fld.chi_w2], expected, rtol=1e-9, atol=1e-9)
    assert np.hypot(*expected) >= np.hypot(s1, s2) - 1e-12  # I + M is positive definite


def test_scalar_and_array_backends_agree(rng):
    """One implementation: evaluating robots one by one equals evaluating them as arrays."""
    xp = array_backend()
    N = 7
    for model in (SingleIntegrator(), Unicycle(k_theta=4.0), Unicycle(heading_law="proportional")):
        dyn = Dynamics(3, model, Star(2.0, 0.3, 3.0), Ellipse(1.0, 2.0), (1.0, 2.0, 0.5), 1.0, 1.0, 0.7, -1.2)
        y = tuple(rng.normal(size=N) for _ in range(6))
        c1, c2 = rng.normal(size=N), rng.normal(size=N)
        F_arr, _ = dyn.rates(y, c1, c2, None, xp)
        for i in range(N):
            F_i, _ = dyn.rates(tuple(float(c[i]) for c in y), float(c1[i]), float(c2[i]), None, SCALAR)
            assert np.allclose([float(np.broadcast_to(c, (N,))[i]) for c in F_arr], F_i, rtol=1e-12, atol=1e-12)


def test_coordination_one_robot_equals_the_laplacian_form(rng):
    G = graph.random_connected(30, 0.1, seed=3)
    w, ref = rng.normal(size=30), rng.normal(size=30)
    ea = np.array([e[0] for e in G.edges])
    eb = np.array([e[1] for e in G.edges])
    all_at_once = coordination_all(w, ref, ea, eb, 2.5)
    assert np.allclose(all_at_once, -2.5 * G.laplacian() @ (w - ref))
    for i in range(30):
        one = coordination(w[i], ref[i], [(w[j], ref[j]) for j in G.neighbours[i]], 2.5)
        assert one == pytest.approx(all_at_once[i], abs=1e-12)


def test_consensus_reaches_the_offsets(rng):
    """w' = w*' - kc L (w - w*): differences converge to Delta_ij = w*_i - w*_j (any connected graph)."""
    for G in (graph.ring(12), graph.star(12), graph.random_connected(12, 0.2, seed=1)):
        ref = rng.uniform(-3, 3, 12)
        w = rng.uniform(-10, 10, 12)
        ea = np.array([e[0] for e in G.edges])
        eb = np.array([e[1] for e in G.edges])
        l2, lmax = G.spectrum()
        h = 0.5 / lmax
        for _ in range(int(12 / (l2 * h))):
            w = w + h * (0.3 + coordination_all(w, ref, ea, eb, 1.0))
        d = (w - ref)[:, None] - (w - ref)[None, :]
        assert np.abs(d).max() < 1e-4
