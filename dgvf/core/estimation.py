"""The target's velocity from its position stream, for the interception feed-forward.

With f = the target's measured position and the paper's law, a target moving at v lags the
robots' centre by about |v| / k. Estimating v and feeding it forward (chi_x += v_hat, and the
position predicted to the present) removes that lag. The estimate is the slope, at the newest
sample, of the least-squares polynomial (order 1 or 2) through the samples of the last
``window`` seconds: exact for uniformly accelerated motion, and it averages measurement noise.
Pure Python: every robot process runs one.
"""

from __future__ import annotations

from collections import deque
from operator import mul


def _solve(a: list[list[float]], bs: list[list[float]]) -> list[list[float]] | None:
    """Gaussian elimination with partial pivoting for a small system, for each right-hand side
    in ``bs`` (one elimination for all: the pivots depend on ``a`` only); None if singular."""
    m, q = len(a), len(bs)
    a = [[*row, *(b[i] for b in bs)] for i, row in enumerate(a)]
    for c in range(m):
        p = max(range(c, m), key=lambda r: abs(a[r][c]))
        if abs(a[p][c]) < 1e-300:
            return None
        a[c], a[p] = a[p], a[c]
        pivot = a[c]
        for r in range(c + 1, m):
            row = a[r]
            f = row[c] / pivot[c]
            a[r] = row[:c] + [x - f * y for x, y in zip(row[c:], pivot[c:], strict=True)]
    xs = []
    for col in range(m, m + q):
        x = [0.0] * m
        for r in range(m - 1, -1, -1):
            x[r] = (a[r][col] - sum(a[r][j] * x[j] for j in range(r + 1, m))) / a[r][r]
        xs.append(x)
    return xs


class TargetEstimator:
    """Position and velocity of the target from timestamped positions (times in seconds)."""

    def __init__(self, n: int, window: float = 0.5, order: int = 2):
        self.n, self.window, self.order = n, window, order
        self.samples: deque[tuple[float, tuple[float, ...]]] = deque()
        self._fit: tuple[float, tuple[float, ...], tuple[float, ...]] | None = None

    @property
    def ready(self) -> bool:
        return bool(self.samples)

    @property
    def last_time(self) -> float | None:
        return self.samples[-1][0] if self.samples else None

    def update(self, t: float, p: tuple[float, ...]) -> bool:
        """Add a sample; samples not newer than the last one are ignored (returns False)."""
        if self.samples and t <= self.samples[-1][0]:
            return False
        self.samples.append((t, tuple(p)))
        while self.samples[0][0] < t - self.window:
            self.samples.popleft()
        self._fit = None
        return True

    def _fitted(self):
        if self._fit is None:
            t_last, p_last = self.samples[-1]
            order = min(self.order, len(self.samples) - 1)
            if order == 0:
                self._fit = (t_last, p_last, (0.0,) * self.n)
                return self._fit
            # the normal equations from columns of powers (a robot process refits at every
            # target sample): ata[r][c] = sum tau^r tau^c, atb[r] = sum tau^r p, by C-level map
            m, n = order + 1, self.n
            taus = [t - t_last for t, _ in self.samples]
            cols = [[1.0] * len(taus), taus, [tau**2 for tau in taus]][:m]
            ata = [[0.0] * m for _ in range(m)]
            for r in range(m):
                for c in range(r, m):
                    ata[r][c] = ata[c][r] = sum(map(mul, cols[r], cols[c]))
            coords = list(zip(*(p for _, p in self.samples), strict=True))
            coefs = _solve(ata, [[sum(map(mul, col, coords[axis])) for col in cols] for axis in range(n)])
            if coefs is None:
                pos, vel = p_last, (0.0,) * n
            else:
                pos, vel = [c[0] for c in coefs], [c[1] for c in coefs]
            self._fit = (t_last, tuple(pos), tuple(vel))
        return self._fit

    def estimate(self, t: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(position predicted to time t, velocity); requires at least one sample."""
        t_last, p, v = self._fitted()
        dt = t - t_last
        return tuple(pj + vj * dt for pj, vj in zip(p, v, strict=True)), v

    def latest(self) -> tuple[float, ...]:
        """The newest measured position, held (the paper's law)."""
        return self.samples[-1][1]
