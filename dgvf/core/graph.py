"""Undirected communication graphs and their Laplacian.

A graph is a sorted tuple of edges (i, j) with i < j over robots 0..N-1. The Laplacian is
L = D - A, so (L v)_i = sum_{j in N_i} (v_i - v_j), which is the coordination term's sum.
The paper assumes a spanning tree; for an undirected graph that means connected, and a graph
that is not connected is refused.
"""

from __future__ import annotations

import random
from collections import deque
from dataclasses import dataclass
from functools import cached_property


class GraphError(ValueError):
    """A graph the controller cannot use."""


@dataclass(frozen=True)
class Graph:
    n: int
    edges: tuple[tuple[int, int], ...]

    def __post_init__(self):
        if self.n < 1:
            raise GraphError("a graph needs at least one robot")
        clean = set()
        for a, b in self.edges:
            if not (0 <= a < self.n and 0 <= b < self.n):
                raise GraphError(f"edge ({a}, {b}) names a robot outside 0..{self.n - 1}")
            if a == b:
                raise GraphError(f"edge ({a}, {b}) is a self-loop")
            clean.add((min(a, b), max(a, b)))
        object.__setattr__(self, "edges", tuple(sorted(clean)))
        missing = self.unreached()
        if missing:
            shown = ", ".join(map(str, missing[:10])) + (" ..." if len(missing) > 10 else "")
            raise GraphError(
                f"the graph is not connected (no spanning tree): robots {shown} cannot be reached "
                f"from robot 0; add edges or choose another graph type")

    @cached_property
    def neighbours(self) -> tuple[tuple[int, ...], ...]:
        nb = [[] for _ in range(self.n)]
        for a, b in self.edges:
            nb[a].append(b)
            nb[b].append(a)
        return tuple(tuple(sorted(x)) for x in nb)

    def degree(self, i: int) -> int:
        return len(self.neighbours[i])

    def unreached(self) -> list[int]:
        nb = [[] for _ in range(self.n)]
        for a, b in self.edges:
            nb[a].append(b)
            nb[b].append(a)
        seen = {0}
        queue = deque([0])
        while queue:
            for j in nb[queue.popleft()]:
                if j not in seen:
                    seen.add(j)
                    queue.append(j)
        return [i for i in range(self.n) if i not in seen]

    def laplacian(self):
        import numpy as np

        L = np.zeros((self.n, self.n))
        for a, b in self.edges:
            L[a, b] = L[b, a] = -1.0
            L[a, a] += 1.0
            L[b, b] += 1.0
        return L

    def spectrum(self) -> tuple[float, float]:
        """(lambda_2, lambda_max) of the Laplacian: consensus rate and delay/step limits."""
        import numpy as np

        if self.n == 1:
            return 0.0, 0.0
        ev = np.linalg.eigvalsh(self.laplacian())
        return float(ev[1]), float(ev[-1])


# --- constructors --------------------------------------------------------------------------------

def ring(n: int) -> Graph:
    return Graph(n, tuple((i, (i + 1) % n) for i in range(n)) if n > 2 else path(n).edges)


def path(n: int) -> Graph:
    return Graph(n, tuple((i, i + 1) for i in range(n - 1)))


def complete(n: int) -> Graph:
    return Graph(n, tuple((i, j) for i in range(n) for j in range(i + 1, n)))


def star(n: int, center: int = 0) -> Graph:
    return Graph(n, tuple((center, j) for j in range(n) if j != center))


def circulant(n: int, offsets: list[int]) -> Graph:
    """Robot i linked to i +- k (mod n) for every k in offsets; offsets (1,) is the ring."""
    if not offsets:
        raise GraphError("circulant graph needs at least one offset")
    for k in offsets:
        if not 0 < k < n:
            raise GraphError(f"circulant offset {k} must be between 1 and {n - 1}")
    return Graph(n, tuple((i, (i + k) % n) for i in range(n) for k in offsets))


def random_connected(n: int, probability: float, seed: int) -> Graph:
    """A uniformly random spanning tree plus every other edge with the given probability (seeded)."""
    if not 0.0 <= probability <= 1.0:
        raise GraphError("random graph probability must be in [0, 1]")
    rng = random.Random(seed)
    order = list(range(n))
    rng.shuffle(order)
    edges = {tuple(sorted((order[k], order[rng.randrange(k)]))) for k in range(1, n)}
    for i in range(n):
        for j in range(i + 1, n):
            if (i, j) not in edges and rng.random() < probability:
                edges.add((i, j))
    return Graph(n, tuple(edges))
