"""Properties of the field for m behaviours (docs/scenarios.md, "The model in one paragraph"), on both backends."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dgvf.core import graph
from dgvf.core.backend import SCALAR, array_backend
from dgvf.core.curves import Circle, Ellipse, Lissajous, Polynomial, Sine, Star
from dgvf.core.field import (
    coordination,
    coordination_all,
    coordination_directed,
    coordination_sum,
    guiding_field,
    leader_coordination,
)
from dgvf.core.models import Dynamics, SingleIntegrator, Unicycle

CURVES = [Circle(3.0), Ellipse(2.0, 0.5), Star(1.5, 0.2, 4.0), Sine(5.0, 100.0),
          Polynomial((0.0, 1.0), (0.0, 0.0, 0.01)), Lissajous((1.0, 2.0, 0.5), (1.0, 2.0, 3.0))]
finite = st.floats(-5, 5, allow_nan=False)
speed = st.floats(-3, 3, allow_nan=False)
gain = st.floats(0.1, 5)
#: m behaviours: curve indices, parameters w_k and speeds w_k*'
behaviours = st.integers(2, 4).flatmap(lambda m: st.tuples(
    st.lists(st.integers(0, len(CURVES) - 1), min_size=m, max_size=m),
    st.lists(finite, min_size=m, max_size=m), st.lists(speed, min_size=m, max_size=m)))


def wedge(vectors):
    """Generalized cross product in R^m of m-1 vectors: component i = det[e_i, v_1 ... v_{m-1}]."""
    m = len(vectors) + 1
    out = np.zeros(m)
    for i in range(m):
        e = np.zeros(m)
        e[i] = 1.0
        out[i] = np.linalg.det(np.column_stack([e, *vectors]))
    return out


def jets_of(ci, w):
    return [CURVES[c].jet(wk, SCALAR) for c, wk in zip(ci, w, strict=True)]


def gradients(n, jets):
    """grad phi_j in R^(n+m): (e_j, -f_1,j', ..., -f_m,j')."""
    m = len(jets)
    out = []
    for j in range(n):
        v = np.zeros(n + m)
        v[j] = 1.0
        for q, jet in enumerate(jets):
            v[n + q] = -jet[1][j]
        out.append(v)
    return out


@settings(max_examples=60, deadline=None)
@given(n=st.sampled_from([2, 3]), fi=st.integers(0, 5), gi=st.integers(0, 5), w1=finite, w2=finite,
       s1=speed, s2=speed, x=st.lists(finite, min_size=3, max_size=3),
       k=st.lists(gain, min_size=3, max_size=3))
def test_reduced_field_equals_the_papers_wedge_product(n, fi, gi, w1, w2, s1, s2, x, k):
    """m = 2: chi = wedge(grad phi_1..grad phi_n, lambda) - sum_j k_j phi_j grad phi_j with the
    paper's lambda = (0, ..., 0, lambda_w2, lambda_w1), lambda_w1 = (-1)^(n+2) w1*',
    lambda_w2 = (-1)^(n+1) w2*'."""
    jets = jets_of([fi, gi], [w1, w2])
    fld = guiding_field(tuple(x[:n]), jets, tuple(k[:n]), (s1, s2))
    grads = gradients(n, jets)
    lam = np.zeros(n + 2)
    lam[n], lam[n + 1] = (-1) ** (n + 1) * s2, (-1) ** (n + 2) * s1
    paper = wedge([*grads, lam]) - sum(k[j] * fld.phi[j] * grads[j] for j in range(n))
    ours = np.array([*fld.chi_x, fld.chi_w1, fld.chi_w2])
    assert np.allclose(paper, ours, rtol=1e-9, atol=1e-9 * (1 + np.abs(paper).max()))


@settings(max_examples=80, deadline=None)
@given(n=st.sampled_from([2, 3]), b=behaviours, x=st.lists(finite, min_size=3, max_size=3),
       k=st.lists(gain, min_size=3, max_size=3))
def test_field_is_the_tangent_with_the_desired_speeds_minus_the_gradient_term(n, b, x, k):
    """Any m: chi = tau - sum_j k_j phi_j grad phi_j, with tau tangent to the manifold
    (tau . grad phi_j = 0 for every j) and tau's w-components the desired speeds w_k*'. For m = 2
    tau is the paper's wedge product; the tangent space is parameterised by its w-components, so
    this pins the field down for every m."""
    ci, w, s = b
    jets = jets_of(ci, w)
    fld = guiding_field(tuple(x[:n]), jets, tuple(k[:n]), tuple(s))
    grads = gradients(n, jets)
    chi = np.array([*fld.chi_x, *fld.chi_w])
    tau = chi + sum(k[j] * fld.phi[j] * grads[j] for j in range(n))
    scale = 1 + np.abs(chi).max() + np.abs(tau).max()
    for gj in grads:
        assert abs(tau @ gj) < 1e-9 * scale * (1 + np.abs(gj).max())
    assert np.allclose(tau[n:], s, atol=1e-9 * scale)


@settings(max_examples=60, deadline=None)
@given(n=st.sampled_from([2, 3]), b=behaviours, k=st.lists(gain, min_size=3, max_size=3))
def test_on_the_manifold_the_field_is_the_feed_forward(n, b, k):
    ci, w, s = b
    m = len(ci)
    jets = jets_of(ci, w)
    x = tuple(sum(jet[0][j] for jet in jets) for j in range(n))  # phi = 0
    dyn = Dynamics(n, SingleIntegrator(), tuple(CURVES[c] for c in ci), tuple(k[:n]), (1.0,) * m,
                   tuple(s))
    rates, _ = dyn.rates((*x, 0.0, *w), (0.0,) * m, None, SCALAR)  # coordination met: c = 0
    for j in range(n):
        feed_forward = sum(sk * jet[1][j] for sk, jet in zip(s, jets, strict=True))
        assert rates[j] == pytest.approx(feed_forward, abs=1e-9)
    assert rates[n + 1:] == pytest.approx(s, abs=1e-9)


@settings(max_examples=80, deadline=None)
@given(n=st.sampled_from([2, 3]), b=behaviours, k=st.lists(gain, min_size=3, max_size=3),
       x=st.lists(finite, min_size=3, max_size=3))
def test_chi_never_vanishes_for_nonzero_desired_speeds(n, b, k, x):
    ci, w, s = b
    if max(abs(v) for v in s) < 1e-3:
        return
    jets = jets_of(ci, w)
    kk = tuple(k[:n])
    # Any state: the whole field is nonzero.
    fld = guiding_field(tuple(x[:n]), jets, kk, tuple(s))
    assert math.hypot(*fld.chi_x, *fld.chi_w) > 0
    # The state where chi_x = 0 (K phi = sum_k w_k*' f_k'): chi_w = (I + M) w*', M the Gram matrix.
    U = np.array([jet[1][:n] for jet in jets])  # (m, n)
    phi = (np.array(s) @ U) / np.array(kk)
    x0 = tuple(sum(jet[0][j] for jet in jets) + phi[j] for j in range(n))
    fld = guiding_field(x0, jets, kk, tuple(s))
    assert max(abs(c) for c in fld.chi_x) < 1e-9 * (1 + np.abs(s).sum()) * 100
    M = U @ U.T
    expected = (np.eye(len(s)) + M) @ np.array(s)
    assert np.allclose(fld.chi_w, expected, rtol=1e-9, atol=1e-9)
    # I + M is positive definite: |chi_w| >= |w*'|
    assert np.linalg.norm(expected) >= np.linalg.norm(s) - 1e-12
    assert np.linalg.eigvalsh(np.eye(len(s)) + M).min() >= 1 - 1e-12


@settings(max_examples=60, deadline=None)
@given(n=st.sampled_from([2, 3]), b=behaviours, k=st.lists(gain, min_size=3, max_size=3),
       x=st.lists(finite, min_size=3, max_size=3))
def test_the_path_error_decays(n, b, k, x):
    """Along chi, phi' = -(I + J J^T) K phi with J = [f_1', ..., f_m']: phi^T K phi decreases."""
    ci, w, s = b
    jets = jets_of(ci, w)
    kk = tuple(k[:n])
    fld = guiding_field(tuple(x[:n]), jets, kk, tuple(s))
    J = np.array([jet[1][:n] for jet in jets]).T  # (n, m)
    phi_rate = np.array(fld.chi_x) - J @ np.array(fld.chi_w)
    kphi = np.array(kk) * np.array(fld.phi)
    expected = -(np.eye(n) + J @ J.T) @ kphi
    assert np.allclose(phi_rate, expected, atol=1e-9 * (1 + np.abs(expected).max()))
    assert kphi @ phi_rate <= 1e-12 * (1 + abs(kphi @ expected))


@pytest.mark.parametrize("m", [2, 3])
def test_scalar_and_array_backends_agree(rng, m):
    """One implementation: evaluating robots one by one equals evaluating them as arrays."""
    xp = array_backend()
    N = 7
    curves = (Star(2.0, 0.3, 3.0), Ellipse(1.0, 2.0),
              Lissajous((0.0, 0.0, 1.5), (0.0, 0.0, 1.0)))[:m]
    for model in (SingleIntegrator(), Unicycle(k_theta=4.0), Unicycle(heading_law="proportional")):
        dyn = Dynamics(3, model, curves, (1.0, 2.0, 0.5), (1.0,) * m, (0.7, -1.2, 0.4)[:m])
        y = tuple(rng.normal(size=N) for _ in range(4 + m))
        c = tuple(rng.normal(size=N) for _ in range(m))
        F_arr, _ = dyn.rates(y, c, None, xp)
        for i in range(N):
            F_i, _ = dyn.rates(tuple(float(v[i]) for v in y), tuple(float(v[i]) for v in c), None,
                               SCALAR)
            ours = [float(np.broadcast_to(v, (N,))[i]) for v in F_arr]
            assert np.allclose(ours, F_i, rtol=1e-12, atol=1e-12)


def test_two_behaviour_call_form_is_the_tuple_form(rng):
    dyn = Dynamics(2, SingleIntegrator(), (Circle(3.0), Star(1.0, 0.2, 3.0)), (1.0, 2.0),
                   (1.0, 1.0), (0.5, 1.5))
    y = (0.3, -0.2, 0.0, 0.4, 1.1)
    assert dyn.rates(y, 0.2, -0.1, None, SCALAR)[0] == dyn.rates(y, (0.2, -0.1), None, SCALAR)[0]
    assert dyn.relaxation_rates(y, 0.2, -0.1, None, SCALAR)[0] == \
        dyn.relaxation_rates(y, (0.2, -0.1), None, SCALAR)[0]
    three = Dynamics(2, SingleIntegrator(), (Circle(3.0), Star(1.0, 0.2, 3.0), Circle(1.0)),
                     (1.0, 2.0), (1.0, 1.0, 1.0), (0.5, 1.5, 1.0))
    with pytest.raises(TypeError, match="one tuple of m components"):
        three.rates((*y, 0.0), 0.2, -0.1, None, SCALAR)


@pytest.mark.parametrize("m", [2, 3, 4])
def test_implicit_solve_inverts_the_relaxation_jacobian_on_the_path(m):
    """(I - a W)^-1 with W the finite-difference Jacobian of the relaxation (coordination with d
    fixed neighbours, and a pinned target's edge on w1) at a state on the path, where the
    omitted sum_j k_j phi_j f_k,j'' terms vanish."""
    n, d, a, kc_leader = 3, 3.0, 0.07, 2.5
    curves = (Circle(3.0), Star(1.5, 0.2, 4.0), Lissajous((0.0, 0.0, 1.5), (0.0, 0.0, 1.0)),
              Ellipse(0.5, 0.2))[:m]
    kc = (1.5, 0.7, 2.0, 0.3)[:m]
    dyn = Dynamics(n, SingleIntegrator(), curves, (1.0, 2.0, 0.5), kc, (0.7, -1.2, 0.4, 2.0)[:m])
    w = (0.3, 1.1, -0.4, 2.0)[:m]
    x = tuple(sum(c.jet(wk, SCALAR)[0][j] for c, wk in zip(curves, w, strict=True))
              for j in range(n))
    y0 = np.array([*x, 0.0, *w])
    ref, S, w_leader = (0.1, -0.2, 0.3, 0.0)[:m], (0.4, 0.2, -0.1, 0.5)[:m], 0.9

    def F(y):
        c = [-kcq * (d * (y[n + 1 + q] - ref[q]) - S[q]) for q, kcq in enumerate(kc)]
        c[0] = c[0] + leader_coordination(y[n + 1], ref[0], w_leader, kc_leader)
        return np.array(dyn.relaxation_rates(tuple(y), tuple(c), None, SCALAR)[0])

    h = 1e-6
    J = np.column_stack([(F(y0 + h * e) - F(y0 - h * e)) / (2 * h) for e in np.eye(len(y0))])
    fld = dyn.field(tuple(y0), None, SCALAR)
    solve = dyn.solver(fld, d, a, SCALAR, leader_gain=kc_leader)
    rng = np.random.default_rng(5)
    for _ in range(3):
        r = rng.normal(size=len(y0))
        r[n] = 0.0  # the heading carries nothing for single integrators
        z = np.array(solve(tuple(r)))
        assert np.allclose((np.eye(len(y0)) - a * J) @ z, r, atol=1e-6)


def test_coordination_one_robot_equals_the_laplacian_form(rng):
    for G in (graph.random_connected(30, 0.1, seed=3), graph.random_connected(30, 0.1, seed=3,
                                                                               directed=True)):
        w, ref = rng.normal(size=30), rng.normal(size=30)
        ea = np.array([e[0] for e in G.edges])
        eb = np.array([e[1] for e in G.edges])
        fn = coordination_directed if G.directed else coordination_all
        all_at_once = fn(w, ref, ea, eb, 2.5)
        assert np.allclose(all_at_once, -2.5 * G.laplacian() @ (w - ref))
        for i in range(30):
            one = coordination(w[i], ref[i], [(w[j], ref[j]) for j in G.neighbours[i]], 2.5)
            assert one == pytest.approx(all_at_once[i], abs=1e-12)
            led = coordination(w[i], ref[i], [(w[j], ref[j]) for j in G.neighbours[i]], 2.5,
                               leader=0.4, kc_leader=1.5)
            assert led == pytest.approx(all_at_once[i] - 1.5 * (w[i] - ref[i] - 0.4), abs=1e-12)
            nb = G.neighbours[i]   # the robot process's form, from the sum over its neighbours
            S = sum(w[j] - ref[j] for j in nb)
            assert coordination_sum(w[i], ref[i], len(nb), S, 2.5) == pytest.approx(one, abs=1e-12)
            assert coordination_sum(w[i], ref[i], len(nb), S, 2.5, leader=0.4,
                                    kc_leader=1.5) == pytest.approx(led, abs=1e-12)


def test_consensus_reaches_the_offsets(rng):
    """w' = w*' - kc L (w - w*): differences reach Delta_ij = w*_i - w*_j (any connected graph)."""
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
