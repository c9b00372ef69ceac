"""Small symmetric positive definite systems S d = b, solved elementwise over robots.

The implicit step's Schur complement on the virtual coordinates (dgvf.core.models.Dynamics.solver)
is m x m and SPD for every robot. Entries are components as everywhere in the core: floats (one
robot) or arrays of shape (N,) (a fleet), so the factorisation is written on them with plain
arithmetic, no pivoting (an SPD matrix needs none) and no numpy linear algebra:

- m = 2: the closed form d1 = (s22 b1 - s12 b2) / det, d2 = (s11 b2 - s12 b1) / det;
- m > 2: S = L D L^T (Gauss elimination of a symmetric matrix, no square roots), then the two
  triangular solves.
"""

from __future__ import annotations

from collections.abc import Callable


def spd_solver(S: list[list]) -> Callable[[list], list]:
    """Factor the SPD matrix ``S`` (m lists of m components; only the lower triangle is read).

    Returns ``solve(b) -> d`` with ``b`` and ``d`` lists of m components. The factorisation is done
    once, so the two solves of a ROS2 step share it.
    """
    m = len(S)
    if m == 2:
        s11, s12, s22 = S[0][0], S[1][0], S[1][1]
        det = s11 * s22 - s12 * s12

        def solve2(b):
            b1, b2 = b
            return [(s22 * b1 - s12 * b2) / det, (s11 * b2 - s12 * b1) / det]

        return solve2
    L = [[None] * m for _ in range(m)]  # unit lower triangle, below the diagonal
    D = [None] * m
    for i in range(m):
        for j in range(i + 1):
            acc = S[i][j]
            for q in range(j):
                acc = acc - L[i][q] * L[j][q] * D[q]
            if i == j:
                D[i] = acc
            else:
                L[i][j] = acc / D[j]

    def solve(b):
        z = list(b)
        for i in range(m):            # L z = b
            for q in range(i):
                z[i] = z[i] - L[i][q] * z[q]
        d = [zi / Di for zi, Di in zip(z, D, strict=True)]
        for i in range(m - 1, -1, -1):  # L^T d = D^-1 z
            for q in range(i + 1, m):
                d[i] = d[i] - L[q][i] * d[q]
        return d

    return solve
