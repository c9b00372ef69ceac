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


def _solve(a: list[list[float]], b: list[float]) -> list[float] | None:
    """Gaussian elimination with partial pivoting for a small system; None if singular."""
    m = len(b)
    a = [[*row, bi] for row, bi in zip(a, b, strict=True)]
    for c in range(m):
        p = max(range(c, m), key=lambda r: abs(a[r][c]))
        if abs(a[p][c]) < 1e-300:
            return None
        a[c], a[p] = a[p], a[c]
        for r in range(c + 1, m):
            f = a[r][c] / a[c][c]
            for j in range(c, m + 1):
                a[r][j] -= f * a[c][j]
    x = [0.0] * m
    for r in range(m - 1, -1, -1):
        x[r] = (a[r][m] - sum(a[r][j] * x[j] for j in range(r + 1, m))) / a[r][r]
    return x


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
            m = order + 1
            taus = [t - t_last for t, _ in self.samples]
            powers = [[tau**j for j in range(m)] for tau in taus]
            ata = [[sum(pw[r] * pw[c] for pw in powers) for c in range(m)] for r in range(m)]
            pos, vel = [], []
            for axis in range(self.n):
                atb = [sum(pw[r] * p[axis] for pw, (_, p) in zip(powers, self.samples, strict=True)) for r in range(m)]
                coef = _solve(ata, atb)
                if coef is None:
                    pos.append(p_last[axis])
                    vel.append(0.0)
                else:
                    pos.append(coef[0])
                    vel.append(coef[1])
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
