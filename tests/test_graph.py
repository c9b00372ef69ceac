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
