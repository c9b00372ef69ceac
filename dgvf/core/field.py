"""The distributed guiding vector field of the paper (sections II-III), once, for m behaviours.

Robot i has position x in R^n and virtual coordinates w_1..w_m; behaviour k is a curve f_k(w_k):
f_1 the interception path (or the target's position), f_2 = g the enclosing orbit, f_3.. further
behaviours on their own clocks. With the paper's lambda (lambda_w1 = (-1)^(n+2) w1*',
lambda_w2 = (-1)^(n+1) w2*' for m = 2) the wedge-product field (paper eq. expansion_higherGVF)
reduces to

    phi    = x - sum_k f_k(w_k)                             path error, R^n
    chi_x  = sum_k w_k*' f_k'(w_k) + v_ff - K phi           (v_ff: target velocity feed-forward)
    chi_wk = w_k*' + sum_j k_j phi_j f_k,j'(w_k)            k = 1..m

and the coordination of eq. (motion_coordination_parts_sur), with Delta_k,ij = w*_k,i - w*_k,j,
adds per coordinate, over the robots i listens to (N_i), with its own gain kc_k,

    X_wk,i = chi_wk,i - kc_k sum_{j in N_i} (w_k,i - w_k,j - Delta_k,ij).

A pinned target is a virtual leader of the w1 consensus: robot i that hears it adds
-kc_L (w1_i - w1*_i - w1_L(t)), with w1_L(t) the target's own parameter (its offset is 0).

The field never vanishes while some w_k*' != 0: if chi_x = 0 then K phi = sum_k w_k*' f_k', so
chi_w = (I + M) w*' with M the Gram matrix of the f_k', and I + M is positive definite.

Vectors are tuples of components, each a float (one robot) or an array (N,) (see dgvf.core.backend).
For m = 2 every sum is evaluated in the order of the original two-term code, so results are
bit-for-bit those of the paper's two behaviours (tests/test_golden_m2.py).
"""

from __future__ import annotations

from typing import NamedTuple

from dgvf.core.backend import dot


class Field(NamedTuple):
    phi: tuple        # path error, n components
    chi_x: tuple      # desired velocity, n components
    chi_w: tuple      # desired rates of w_1..w_m before coordination, m components
    d: tuple          # f_k'(w_k), m tuples of n components (the W-solve, the heading feed-forward)
    dd: tuple         # f_k''(w_k), likewise

    # The two-behaviour names (f = f_1, g = f_2).
    @property
    def chi_w1(self):
        return self.chi_w[0]

    @property
    def chi_w2(self):
        return self.chi_w[1]

    @property
    def df(self) -> tuple:
        return self.d[0]

    @property
    def dg(self) -> tuple:
        return self.d[1]

    @property
    def ddf(self) -> tuple:
        return self.dd[0]

    @property
    def ddg(self) -> tuple:
        return self.dd[1]


def guiding_field(x: tuple, jets: tuple, k: tuple, speeds: tuple,
                  v_ff: tuple | None = None) -> Field:
    """The path-following part chi of the field for robots at x.

    ``jets`` holds one jet (f_k, f_k', f_k'') per behaviour (m >= 2), each a tuple of 3 component
    tuples (dgvf.core.curves); ``k`` the n path gains k_j (1/s); ``speeds`` the m desired parametric
    speeds w_k*' (1/s); ``v_ff`` an optional velocity added to chi_x (a moving target's estimate).
    """
    n = len(x)
    d = tuple(jet[1][:n] for jet in jets)
    dd = tuple(jet[2][:n] for jet in jets)
    # f_1 and f_2 in one pass, then the further behaviours: ((x - f_1) - f_2) - f_3 ...
    # (positions have 3 components, x has n: zip stops at n)
    phi = [xj - a - b for xj, a, b in zip(x, jets[0][0], jets[1][0], strict=False)]
    for jet in jets[2:]:
        phi = [pj - c for pj, c in zip(phi, jet[0], strict=False)]
    phi = tuple(phi)
    kphi = tuple(kj * pj for kj, pj in zip(k, phi, strict=True))
    s1, s2 = speeds[0], speeds[1]
    if len(jets) == 2:
        chi_x = tuple(s1 * a + s2 * b - c for a, b, c in zip(d[0], d[1], kphi, strict=True))
    else:
        v = [s1 * a + s2 * b for a, b in zip(d[0], d[1], strict=True)]
        for sk, dk in zip(speeds[2:], d[2:], strict=True):
            v = [vj + sk * b for vj, b in zip(v, dk, strict=True)]
        chi_x = tuple(vj - c for vj, c in zip(v, kphi, strict=True))
    if v_ff is not None:
        chi_x = tuple(c + v for c, v in zip(chi_x, v_ff, strict=True))
    chi_w = tuple(sk + dot(kphi, dk) for sk, dk in zip(speeds, d, strict=True))
    return Field(phi, chi_x, chi_w, d, dd)


def coordination(w_i: float, ref_i: float, neighbours: list[tuple[float, float]], kc: float,
                 leader: float | None = None, kc_leader: float = 0.0) -> float:
    """One robot's coordination term for one coordinate w_k (floats; the robot process's form).

        -kc sum_j (w_i - w_j - (w*_i - w*_j))  [ - kc_L (w_i - w*_i - w_L) ]

    ``neighbours`` holds (w_j, w*_j) of the robots i listens to; ``leader`` is the virtual leader's
    parameter w1_L(t) when robot i hears a pinned target (w1 only), with gain ``kc_leader``.
    """
    own = w_i - ref_i
    total = 0.0
    for w_j, ref_j in neighbours:
        total += own - (w_j - ref_j)
    c = -kc * total
    if leader is not None:
        c = c + leader_coordination(w_i, ref_i, leader, kc_leader)
    return c


def coordination_sum(w_i: float, ref_i: float, d: int, S: float, kc: float,
                     leader: float | None = None, kc_leader: float = 0.0) -> float:
    """:func:`coordination` from d neighbours and their sum S = sum_j (w_j - w*_j):
    -kc (d (w_i - w*_i) - S), the same up to rounding and cheaper (no list of pairs); the robot
    process's form (dgvf.core.scalar_step inlines it)."""
    c = -kc * (d * (w_i - ref_i) - S)
    if leader is not None:
        c = c + leader_coordination(w_i, ref_i, leader, kc_leader)
    return c


def leader_coordination(w, ref, leader, kc_leader):
    """-kc_L (w1_i - w1*_i - w1_L): the directed edge from a pinned target (floats or arrays)."""
    return -kc_leader * ((w - ref) - leader)


def coordination_all(w, ref, edges_a, edges_b, kc: float):
    """All robots at once, undirected graph: -kc L (w - w*), edges as index arrays (a < b)."""
    import numpy as np

    e = (w[edges_a] - ref[edges_a]) - (w[edges_b] - ref[edges_b])
    n = w.shape[0]
    return -kc * (np.bincount(edges_a, e, n) - np.bincount(edges_b, e, n))


def coordination_directed(w, ref, sources, listeners, kc: float):
    """All robots at once over a directed graph: -kc (D_in - A)(w - w*).

    Edge e runs from ``sources[e]`` to ``listeners[e]`` (the listener hears the source); only
    listeners are pulled, so a root keeps its own w.
    """
    import numpy as np

    e = (w[listeners] - ref[listeners]) - (w[sources] - ref[sources])
    return -kc * np.bincount(listeners, e, w.shape[0])
