import math

import numpy as np
import pytest

from dgvf.core import graph


def test_constructors():
    assert len(graph.ring(10).edges) == 10
    assert len(graph.path(10).edges) == 9
    assert len(graph.complete(10).edges) == 45
    s = graph.star(10, center=3)
    assert s.degree(3) == 9 and all(s.degree(i) == 1 for i in range(10) if i != 3)
    c = graph.circulant(82, [1, 5, 25])
    assert all(c.degree(i) == 6 for i in range(82))


def test_laplacian_rows_sum_to_zero_and_ring_spectrum():
    G = graph.random_connected(40, 0.05, seed=7)
    L = G.laplacian()
    assert np.allclose(L.sum(axis=1), 0) and np.allclose(L, L.T)
    l2, lmax = graph.ring(20).spectrum()
    assert l2 == pytest.approx(2 - 2 * math.cos(2 * math.pi / 20))
    assert lmax == pytest.approx(4.0)


def test_random_connected_is_seeded_and_connected():
    a = graph.random_connected(50, 0.0, seed=1)
    assert a == graph.random_connected(50, 0.0, seed=1)
    assert len(a.edges) == 49  # a spanning tree and nothing else at p = 0
    assert graph.random_connected(50, 0.2, seed=2) != graph.random_connected(50, 0.2, seed=3)


@pytest.mark.parametrize("make, fragment", [
    (lambda: graph.Graph(4, ((0, 1), (2, 3))), "not connected"),
    (lambda: graph.Graph(3, ((0, 0), (1, 2))), "self-loop"),
    (lambda: graph.Graph(3, ((0, 5),)), "outside 0..2"),
    (lambda: graph.circulant(5, [5]), "between 1 and 4"),
])
def test_bad_graphs_are_refused(make, fragment):
    with pytest.raises(graph.GraphError, match=fragment):
        make()


# --- directed graphs ----------------------------------------------------------------------------

def test_directed_constructors_and_in_neighbours():
    s = graph.star(6, center=2, directed=True)
    assert s.in_neighbours[2] == () and all(s.in_neighbours[i] == (2,) for i in range(6) if i != 2)
    assert s.neighbours == s.in_neighbours  # an agent subscribes to the robots it listens to
    assert s.out_neighbours[2] == (0, 1, 3, 4, 5) and s.roots == (2,)
    chain = graph.path(5, directed=True)
    assert chain.in_neighbours == ((), (0,), (1,), (2,), (3,)) and chain.roots == (0,)
    cycle = graph.ring(5, directed=True)
    assert cycle.in_neighbours == ((4,), (0,), (1,), (2,), (3,)) and cycle.roots == tuple(range(5))
    assert all(cycle.degree(i) == 1 for i in range(5))
    assert graph.circulant(8, [1, 3], directed=True).in_neighbours[0] == (5, 7)
    r = graph.random_connected(30, 0.02, seed=4, directed=True)
    assert r == graph.random_connected(30, 0.02, seed=4, directed=True) and r.roots


def test_directed_laplacian_is_in_degree_minus_adjacency():
    G = graph.Graph(4, ((0, 1), (0, 2), (2, 3), (1, 3)), directed=True)
    L = G.laplacian()
    assert np.allclose(L.sum(axis=1), 0)
    assert np.allclose(L, [[0, 0, 0, 0], [-1, 1, 0, 0], [-1, 0, 1, 0], [0, -1, -1, 2]])
    l2, lmax = graph.ring(6, directed=True).spectrum()
    assert l2 == pytest.approx(1 - math.cos(2 * math.pi / 6))  # eigenvalues 1 - e^{2 pi i k / n}
    assert lmax == pytest.approx(2.0)


def test_a_directed_graph_without_a_spanning_tree_names_the_unreached_robots():
    # two roots (0 and 3) each reaching only their own part
    with pytest.raises(graph.GraphError,
                       match=r"no spanning tree.*robot 0.*does not reach robots 3, 4"):
        graph.Graph(5, ((0, 1), (1, 2), (3, 4)), directed=True)
    # undirected the same edges would still be disconnected; direction matters: 1 -> 0 only
    with pytest.raises(graph.GraphError, match="does not reach robots 2"):
        graph.Graph(3, ((1, 0), (2, 0)), directed=True)
    assert graph.Graph(3, ((1, 0), (1, 2)), directed=True).roots == (1,)


def consensus(G, ref, w, speed, T, h):
    """w' = w*' - (D_in - A)(w - w*) by explicit Euler (one coordinate's pure consensus)."""
    from dgvf.core.field import coordination_directed

    src = np.array([e[0] for e in G.edges])
    dst = np.array([e[1] for e in G.edges])
    for _ in range(int(T / h)):
        w = w + h * (speed + coordination_directed(w, ref, src, dst, 1.0))
    return w


def test_leader_follower_the_root_keeps_its_clock_and_followers_reach_its_value_plus_offsets(rng):
    """Directed star: the leader (root) hears nobody, so w_L = w_L(0) + w*' t exactly; each
    follower converges to w_L - w*_L + w*_i."""
    G = graph.star(8, center=0, directed=True)
    ref, w0 = rng.uniform(-3, 3, 8), rng.uniform(-10, 10, 8)
    T, speed = 20.0, 0.7
    w = consensus(G, ref, w0, speed, T, 1e-3)
    assert w[0] == pytest.approx(w0[0] + speed * T, abs=1e-9)
    assert np.abs((w - ref) - (w[0] - ref[0])).max() < 1e-6


def test_a_chain_and_a_directed_cycle_reach_the_offsets(rng):
    """Directed path (a chain from its root: the root's value propagates) and a directed cycle
    (every robot a root: they agree on a weighted average) both reach Delta_ij."""
    for G, T in ((graph.path(6, directed=True), 60.0), (graph.ring(6, directed=True), 80.0)):
        ref, w0 = rng.uniform(-3, 3, 6), rng.uniform(-10, 10, 6)
        w = consensus(G, ref, w0, 0.3, T, 2e-3)
        d = (w - ref)[:, None] - (w - ref)[None, :]
        assert np.abs(d).max() < 1e-6, G
        if G.roots == (0,):
            assert w[0] == pytest.approx(w0[0] + 0.3 * T, abs=1e-9)
        else:  # a balanced digraph (in-degree = out-degree) agrees on the average of w - w*
            assert np.mean(w - ref) == pytest.approx(np.mean(w0 - ref) + 0.3 * T, abs=1e-9)
