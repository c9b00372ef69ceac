"""The distributed guiding vector field of the paper (sections II-III), written once.

Robot i has position x in R^n and virtual coordinates w1, w2; f(w1) is the interception path and
g(w2) the enclosing orbit. With the paper's lambda_w1 = (-1)^(n+2) w1*' and
lambda_w2 = (-1)^(n+1) w2*', the wedge-product field (paper eq. expansion_higherGVF) reduces to

    phi    = x - f(w1) - g(w2)                           path error, R^n
    chi_x  = w1*' f'(w1) + w2*' g'(w2) + v_ff - K phi    (v_ff: target velocity feed-forward, 0 in the paper)
    chi_w1 = w1*' + sum_j k_j phi_j f_j'(w1)
    chi_w2 = w2*' + sum_j k_j phi_j g_j'(w2)

and the coordination of eq. (motion_coordination_parts_sur), with Delta_ij = w*_i - w*_j, adds

    X_w1,i = chi_w1,i - kc1 sum_{j in N_i} (w1_i - w1_j - Delta1_ij)      (w2 likewise with kc2).

Vectors are tuples of components, each a float (one robot) or an array (N,) (see dgvf.core.backend).
"""

from __future__ import annotations

from typing import NamedTuple

from dgvf.core.backend import dot


class Field(NamedTuple):
    phi: tuple        # path error, n components
    chi_x: tuple      # desired velocity, n components
    chi_w1: object    # desired rate of w1 before coordination
    chi_w2: object
    df: tuple         # f'(w1), n components (kept for the W-solve and the heading feed-forward)
    dg: tuple         # g'(w2)
    ddf: tuple        # f''(w1)
    ddg: tuple        # g''(w2)


def guiding_field(x: tuple, f_jet: tuple, g_jet: tuple, k: tuple, w1_speed: float,
                  w2_speed: float, v_ff: tuple | None = None) -> Field:
    """The path-following part chi of the field for robots at x with jets f = (f, f', f''), g likewise.

    ``k`` holds the n path gains k_j; ``w1_speed``, ``w2_speed`` are the desired parametric speeds
    w1*', w2*'; ``v_ff`` an optional velocity added to chi_x (a moving target's estimated velocity).
    """
    n = len(x)
    f, df, ddf = (c[:n] for c in f_jet)
    g, dg, ddg = (c[:n] for c in g_jet)
    phi = tuple(xj - fj - gj for xj, fj, gj in zip(x, f, g, strict=True))
    kphi = tuple(kj * pj for kj, pj in zip(k, phi, strict=True))
    chi_x = tuple(w1_speed * a + w2_speed * b - c for a, b, c in zip(df, dg, kphi, strict=True))
    if v_ff is not None:
        chi_x = tuple(c + v for c, v in zip(chi_x, v_ff, strict=True))
    chi_w1 = w1_speed + dot(kphi, df)
    chi_w2 = w2_speed + dot(kphi, dg)
    return Field(phi, chi_x, chi_w1, chi_w2, df, dg, ddf, ddg)


def coordination(w_i: float, ref_i: float, neighbours: list[tuple[float, float]], kc: float) -> float:
    """-kc sum_j (w_i - w_j - (w*_i - w*_j)) for one robot; ``neighbours`` holds (w_j, w*_j)."""
    own = w_i - ref_i
    total = 0.0
    for w_j, ref_j in neighbours:
        total += own - (w_j - ref_j)
    return -kc * total


def coordination_all(w, ref, edges_a, edges_b, kc: float):
    """The same term for all robots at once: -kc L (w - w*), with the graph as edge index arrays."""
    import numpy as np

    e = (w[edges_a] - ref[edges_a]) - (w[edges_b] - ref[edges_b])
    n = w.shape[0]
    return -kc * (np.bincount(edges_a, e, n) - np.bincount(edges_b, e, n))
