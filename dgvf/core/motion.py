"""How the target moves: the scenario's path, waypoints, a seeded random walk, or a replayed CSV.

Every motion is a deterministic function of time, ``position(t)`` in R^n, so the target process,
the simulator and the monitor agree on where the target is without talking to each other.
"""

from __future__ import annotations

import bisect
import csv
import itertools
import math
import random
from dataclasses import dataclass, field
from pathlib import Path

from dgvf.core.backend import SCALAR
from dgvf.core.curves import Curve


class Motion:
    n: int

    def position(self, t: float) -> tuple[float, ...]:
        raise NotImplementedError

    def velocity(self, t: float, dt: float = 1e-3) -> tuple[float, ...]:
        a, b = self.position(t - dt), self.position(t + dt)
        return tuple((q - p) / (2 * dt) for p, q in zip(a, b, strict=True))


@dataclass(frozen=True)
class FixedMotion(Motion):
    n: int
    point: tuple[float, ...]

    def position(self, t):
        return self.point


@dataclass(frozen=True)
class PathMotion(Motion):
    """p(t) = curve(start + rate t)."""

    n: int
    curve: Curve
    rate: float
    start: float = 0.0

    def position(self, t):
        return tuple(self.curve.jet(self.start + self.rate * t, SCALAR)[0][: self.n])

    def velocity(self, t, dt=None):
        dp = self.curve.jet(self.start + self.rate * t, SCALAR)[1]
        return tuple(self.rate * c for c in dp[: self.n])


@dataclass(frozen=True)
class WaypointsMotion(Motion):
    """Straight legs between waypoints at constant speed; ``loop`` returns to the first."""

    n: int
    points: tuple[tuple[float, ...], ...]
    speed: float
    loop: bool = True

    def __post_init__(self):
        pts = list(self.points) + ([self.points[0]] if self.loop else [])
        cum = [0.0]
        for a, b in itertools.pairwise(pts):
            cum.append(cum[-1] + math.dist(a, b))
        object.__setattr__(self, "_pts", pts)
        object.__setattr__(self, "_cum", cum)

    def position(self, t):
        total = self._cum[-1]
        s = self.speed * max(t, 0.0)
        s = s % total if (self.loop and total > 0) else min(s, total)
        j = min(bisect.bisect_right(self._cum, s) - 1, len(self._pts) - 2)
        seg = self._cum[j + 1] - self._cum[j]
        u = 0.0 if seg == 0 else (s - self._cum[j]) / seg
        a, b = self._pts[j], self._pts[j + 1]
        return tuple(p + u * (q - p) for p, q in zip(a, b, strict=True))


@dataclass
class RandomWalkMotion(Motion):
    """Velocity an Ornstein-Uhlenbeck process of typical ``speed`` and correlation ``turn_time``.

    Sampled on a fixed 10 ms grid from a seeded generator and interpolated, so every process
    computes the same path; the velocity reflects off ``bounds``.
    """

    n: int
    speed: float
    turn_time: float
    start: tuple[float, ...]
    bounds: tuple[tuple[float, ...], tuple[float, ...]] | None
    seed: int
    dt: float = 0.01
    _xs: list = field(default_factory=list, repr=False)
    _v: list = field(default_factory=list, repr=False)

    def __post_init__(self):
        self._rng = random.Random(f"random_walk/{self.seed}")
        self._xs = [tuple(self.start)]
        self._v = [self._rng.gauss(0, self.speed / math.sqrt(self.n)) for _ in range(self.n)]

    def _extend(self, k: int):
        a = math.exp(-self.dt / self.turn_time)
        sigma = self.speed / math.sqrt(self.n) * math.sqrt(1 - a * a)
        while len(self._xs) <= k:
            self._v = [a * v + sigma * self._rng.gauss(0, 1) for v in self._v]
            x = [p + v * self.dt for p, v in zip(self._xs[-1], self._v, strict=True)]
            if self.bounds is not None:
                for j in range(self.n):
                    lo, hi = self.bounds[0][j], self.bounds[1][j]
                    if x[j] < lo or x[j] > hi:
                        x[j] = min(max(x[j], lo), hi)
                        self._v[j] = -self._v[j]
            self._xs.append(tuple(x))

    def position(self, t):
        u = max(t, 0.0) / self.dt
        k = int(u)
        self._extend(k + 1)
        a, b = self._xs[k], self._xs[k + 1]
        f = u - k
        return tuple(p + f * (q - p) for p, q in zip(a, b, strict=True))


@dataclass(frozen=True)
class ReplayMotion(Motion):
    """Linear interpolation of recorded (t, x, y[, z]) samples."""

    n: int
    times: tuple[float, ...]
    points: tuple[tuple[float, ...], ...]
    loop: bool = False

    def position(self, t):
        t0, t1 = self.times[0], self.times[-1]
        if self.loop and t1 > t0:
            t = t0 + (t - t0) % (t1 - t0)
        if t <= t0:
            return self.points[0]
        if t >= t1:
            return self.points[-1]
        j = bisect.bisect_right(self.times, t) - 1
        u = (t - self.times[j]) / (self.times[j + 1] - self.times[j])
        return tuple(p + u * (q - p) for p, q in zip(self.points[j], self.points[j + 1], strict=True))


def read_trajectory(path: Path, n: int) -> tuple[tuple[float, ...], tuple[tuple[float, ...], ...]]:
    """Read t, x, y[, z] rows (a header line is allowed); errors name the file and the line."""
    times, points = [], []
    with open(path, newline="") as fh:
        for lineno, row in enumerate(csv.reader(fh), start=1):
            if not row or row[0].strip().startswith("#"):
                continue
            try:
                values = [float(c) for c in row]
            except ValueError:
                if lineno == 1:
                    continue  # header
                raise ValueError(f"{path}:{lineno}: not a number in {row}") from None
            if len(values) < 1 + n:
                raise ValueError(f"{path}:{lineno}: expected t and {n} coordinates, got {len(values)} values")
            if not all(math.isfinite(v) for v in values):
                raise ValueError(f"{path}:{lineno}: values must be finite")
            if times and values[0] <= times[-1]:
                raise ValueError(f"{path}:{lineno}: times must increase")
            times.append(values[0])
            points.append(tuple(values[1:1 + n]))
    if len(times) < 2:
        raise ValueError(f"{path}: needs at least two samples")
    return tuple(times), tuple(points)
