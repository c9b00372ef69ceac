"""Communication graphs, undirected or directed, and their Laplacian.

Undirected: a sorted tuple of edges (i, j) with i < j over robots 0..N-1; robot i listens to all
its neighbours. Directed: an edge (i, j) means robot j listens to robot i (information flows
along the edge); robot j's in-neighbours are the robots it listens to, and an agent subscribes to
those only. In both cases ``neighbours[i]`` is the set robot i listens to, and the Laplacian is

    L = D_in - A,   A_ij = 1 if robot i listens to robot j,

so (L v)_i = sum_{j in N_i} (v_i - v_j), the coordination term's sum. Consensus needs a
(directed) spanning tree: some robot, the root, from which every robot can be reached along the
edges (paper Assumption 1). For an undirected graph that means connected. A graph without one is
refused, naming the robots that cannot be reached.
"""

from __future__ import annotations

import random
from collections import deque
from dataclasses import dataclass
from functools import cached_property


class GraphError(ValueError):
    """A graph the controller cannot use."""


def format_ids(ids) -> str:
    """Robot ids for a message: the first ten, then an ellipsis."""
    ids = list(ids)
    return ", ".join(map(str, ids[:10])) + (" ..." if len(ids) > 10 else "")


@dataclass(frozen=True)
class Graph:
    n: int
    edges: tuple[tuple[int, int], ...]
    directed: bool = False

    def __post_init__(self):
        if self.n < 1:
            raise GraphError("a graph needs at least one robot")
        clean = set()
        for a, b in self.edges:
            if not (0 <= a < self.n and 0 <= b < self.n):
                raise GraphError(f"edge ({a}, {b}) names a robot outside 0..{self.n - 1}")
            if a == b:
                raise GraphError(f"edge ({a}, {b}) is a self-loop")
            clean.add((a, b) if self.directed else (min(a, b), max(a, b)))
        object.__setattr__(self, "edges", tuple(sorted(clean)))
        if self.directed:
            root, missing = self.best_root()
            if missing:
                raise GraphError(
                    f"the directed graph has no spanning tree: no robot reaches all others "
                    f"along the edges (an edge [i, j] means robot j listens to robot i); robot "
                    f"{root}, which reaches the most, does not reach robots "
                    f"{format_ids(missing)}; add edges towards them or choose another graph")
        else:
            missing = self.unreached()
            if missing:
                raise GraphError(
                    f"the graph is not connected (no spanning tree): robots "
                    f"{format_ids(missing)} cannot be reached from robot 0; add edges or choose "
                    f"another graph type")

    @cached_property
    def in_neighbours(self) -> tuple[tuple[int, ...], ...]:
        """The robots each robot listens to (for an undirected graph: all its neighbours)."""
        nb = [[] for _ in range(self.n)]
        for a, b in self.edges:
            nb[b].append(a)
            if not self.directed:
                nb[a].append(b)
        return tuple(tuple(sorted(x)) for x in nb)

    @cached_property
    def out_neighbours(self) -> tuple[tuple[int, ...], ...]:
        """The robots that listen to each robot."""
        nb = [[] for _ in range(self.n)]
        for a, b in self.edges:
            nb[a].append(b)
            if not self.directed:
                nb[b].append(a)
        return tuple(tuple(sorted(x)) for x in nb)

    @property
    def neighbours(self) -> tuple[tuple[int, ...], ...]:
        """The robots each robot listens to: the keys its agent subscribes to."""
        return self.in_neighbours

    def degree(self, i: int) -> int:
        """Robot i's number of neighbours in its consensus sum (its in-degree)."""
        return len(self.in_neighbours[i])

    def reached_from(self, sources) -> set[int]:
        """Robots reached from ``sources`` along the edges (information flow)."""
        seen = set(sources)
        queue = deque(seen)
        out = self.out_neighbours
        while queue:
            for j in out[queue.popleft()]:
                if j not in seen:
                    seen.add(j)
                    queue.append(j)
        return seen

    def unreached(self) -> list[int]:
        seen = self.reached_from([0])
        return [i for i in range(self.n) if i not in seen]

    def best_root(self) -> tuple[int, list[int]]:
        """The robot that reaches the most others, and the robots it does not reach."""
        best, best_seen = 0, set()
        for r in range(self.n):
            seen = self.reached_from([r])
            if len(seen) > len(best_seen):
                best, best_seen = r, seen
            if len(seen) == self.n:
                break
        return best, [i for i in range(self.n) if i not in best_seen]

    @cached_property
    def roots(self) -> tuple[int, ...]:
        """Robots from which every robot is reached (all, for a connected undirected graph)."""
        if not self.directed:
            return tuple(range(self.n))
        return tuple(r for r in range(self.n) if len(self.reached_from([r])) == self.n)

    def laplacian(self):
        """L = D_in - A (symmetric for an undirected graph), a dense (n, n) array."""
        import numpy as np

        L = np.zeros((self.n, self.n))
        for i, nb in enumerate(self.in_neighbours):
            for j in nb:
                L[i, j] = -1.0
            L[i, i] = float(len(nb))
        return L

    def spectrum(self) -> tuple[float, float]:
        """(lambda_2, lambda_max) of the Laplacian: consensus rate and delay/step limits.

        Directed: the smallest real part among the nonzero eigenvalues (the slowest mode's
        decay rate) and the largest modulus.
        """
        import numpy as np

        if self.n == 1:
            return 0.0, 0.0
        if not self.directed:
            ev = np.linalg.eigvalsh(self.laplacian())
            return float(ev[1]), float(ev[-1])
        ev = np.linalg.eigvals(self.laplacian())
        ev = ev[np.argsort(ev.real)]
        return float(ev[1].real), float(np.abs(ev).max())


# --- constructors --------------------------------------------------------------------------------

def ring(n: int, directed: bool = False) -> Graph:
    """A cycle 0 - 1 - ... - n-1 - 0; directed: i -> i+1 (robot i+1 listens to robot i)."""
    if n <= 2:
        return path(n, directed)
    return Graph(n, tuple((i, (i + 1) % n) for i in range(n)), directed)


def path(n: int, directed: bool = False) -> Graph:
    """A chain 0 - 1 - ... - n-1; directed: 0 -> 1 -> ... (each robot listens to the previous)."""
    return Graph(n, tuple((i, i + 1) for i in range(n - 1)), directed)


def complete(n: int, directed: bool = False) -> Graph:
    """Every pair; directed: both directions (every robot listens to every other)."""
    if directed:
        return Graph(n, tuple((i, j) for i in range(n) for j in range(n) if i != j), True)
    return Graph(n, tuple((i, j) for i in range(n) for j in range(i + 1, n)))


def star(n: int, center: int = 0, directed: bool = False) -> Graph:
    """The center linked to every robot; directed: leader -> followers (they listen to it)."""
    return Graph(n, tuple((center, j) for j in range(n) if j != center), directed)


def circulant(n: int, offsets: list[int], directed: bool = False) -> Graph:
    """Robot i linked to i +- k (mod n) for every k in offsets; directed: i -> i + k only."""
    if not offsets:
        raise GraphError("circulant graph needs at least one offset")
    for k in offsets:
        if not 0 < k < n:
            raise GraphError(f"circulant offset {k} must be between 1 and {n - 1}")
    return Graph(n, tuple((i, (i + k) % n) for i in range(n) for k in offsets), directed)


def random_connected(n: int, probability: float, seed: int, directed: bool = False) -> Graph:
    """A uniformly random spanning tree plus every other edge with the given probability (seeded).

    Directed: the tree's edges point away from its root, and every other ordered pair is an edge
    with the given probability.
    """
    if not 0.0 <= probability <= 1.0:
        raise GraphError("random graph probability must be in [0, 1]")
    rng = random.Random(seed)
    order = list(range(n))
    rng.shuffle(order)
    if directed:
        edges = {(order[rng.randrange(k)], order[k]) for k in range(1, n)}
        for i in range(n):
            for j in range(n):
                if i != j and (i, j) not in edges and rng.random() < probability:
                    edges.add((i, j))
        return Graph(n, tuple(edges), True)
    edges = {tuple(sorted((order[k], order[rng.randrange(k)]))) for k in range(1, n)}
    for i in range(n):
        for j in range(i + 1, n):
            if (i, j) not in edges and rng.random() < probability:
                edges.add((i, j))
    return Graph(n, tuple(edges))
