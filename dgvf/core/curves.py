"""Curve families: the interception path f(w1) and enclosing orbits g(w2).

A curve maps a parameter s (w1 or w2) to R^3 and gives its first and second derivatives exactly:
``curve.jet(s, xp) -> (p, dp, ddp)``, each a tuple of three components (z is 0.0 for planar
curves; a 2D scenario uses x and y). ``s`` is a float (one robot, ``xp = SCALAR``) or an array
(a group of robots, ``xp = array_backend()``). Parameters are bound at construction (frozen
dataclasses); the state is passed in. Units: metres, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

from dgvf.core.expressions import Expression1D

Vec = tuple  # (x, y, z) components: floats or arrays of shape (N,)
TAU = 2.0 * math.pi


class Curve:
    """Base class. Subclasses implement ``jet``; ``period`` is set for closed curves."""

    period: float | None = None
    planar: bool = True  # z is identically zero

    def jet(self, s, xp) -> tuple[Vec, Vec, Vec]:
        raise NotImplementedError

    def select(self, index: int) -> Curve:
        """The curve of the ``index``-th robot of the group using this curve."""
        return self


def _zero(s):
    # A zero component is the float 0.0 on both backends: it broadcasts, and costs nothing.
    return 0.0


@dataclass(frozen=True)
class Constant(Curve):
    """g(s) = point: a fixed offset, e.g. a robot's place in a formation."""

    point: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "planar", self.point[2] == 0.0)

    def jet(self, s, xp):
        z = _zero(s)
        p = (self.point[0] + z, self.point[1] + z, self.point[2] + z)
        return p, (z, z, z), (z, z, z)


@dataclass(frozen=True)
class Points(Curve):
    """One constant offset per robot of a group (a formation shape); robot j gets points[j]."""

    points: tuple[tuple[float, float, float], ...]

    def __post_init__(self):
        object.__setattr__(self, "planar", all(p[2] == 0.0 for p in self.points))

    @cached_property
    def _columns(self):
        import numpy as np

        return tuple(np.array(c, dtype=float) for c in zip(*self.points, strict=True))

    def jet(self, s, xp):
        if xp.name == "scalar":
            raise TypeError("Points holds one offset per robot: call select(j) for one robot")
        z = _zero(s)
        return tuple(c + z for c in self._columns), (z, z, z), (z, z, z)

    def select(self, index):
        return Constant(tuple(float(v) for v in self.points[index]))


@dataclass(frozen=True)
class Line(Curve):
    """p = origin + s * direction."""

    direction: tuple[float, float, float] = (1.0, 0.0, 0.0)
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "planar", self.direction[2] == 0.0 and self.origin[2] == 0.0)

    def jet(self, s, xp):
        z = _zero(s)
        p = tuple(o + d * s for o, d in zip(self.origin, self.direction, strict=True))
        return p, tuple(d + z for d in self.direction), (z, z, z)


@dataclass(frozen=True)
class Sine(Curve):
    """p = (s, A sin(2 pi s / wavelength + phase), 0); the paper's formation path is A=5, wavelength=100."""

    amplitude: float
    wavelength: float
    phase: float = 0.0

    def jet(self, s, xp):
        a = TAU / self.wavelength
        arg = a * s + self.phase
        sn, cs = xp.sin(arg), xp.cos(arg)
        z = _zero(s)
        A = self.amplitude
        return (s, A * sn, z), (1.0 + z, A * a * cs, z), (z, -A * a * a * sn, z)


@dataclass(frozen=True)
class Polynomial(Curve):
    """Each component a polynomial in s, coefficients lowest order first: x = sum_k x[k] s^k."""

    x: tuple[float, ...] = (0.0,)
    y: tuple[float, ...] = (0.0,)
    z: tuple[float, ...] = (0.0,)

    def __post_init__(self):
        object.__setattr__(self, "planar", all(c == 0.0 for c in self.z))

    @staticmethod
    def _poly_jet(c, s):
        # Horner for p, p', p'' together.
        p, dp, ddp = 0.0, 0.0, 0.0
        for coeff in reversed(c):
            ddp = ddp * s + 2.0 * dp
            dp = dp * s + p
            p = p * s + coeff
        return p, dp, ddp

    def jet(self, s, xp):
        jx, jy, jz = (self._poly_jet(c, s) for c in (self.x, self.y, self.z))
        return (jx[0], jy[0], jz[0]), (jx[1], jy[1], jz[1]), (jx[2], jy[2], jz[2])


@dataclass(frozen=True)
class Ellipse(Curve):
    """p = (a cos s, b sin s, 0); a circle when a = b."""

    a: float
    b: float
    period = TAU

    def jet(self, s, xp):
        c, sn = xp.cos(s), xp.sin(s)
        z = _zero(s)
        a, b = self.a, self.b
        return (a * c, b * sn, z), (-a * sn, b * c, z), (-a * c, -b * sn, z)


def Circle(radius: float) -> Ellipse:
    """p = radius (cos s, sin s, 0)."""
    return Ellipse(radius, radius)


@dataclass(frozen=True)
class Star(Curve):
    """p = radius (cos s + ratio sin(k s), sin s + ratio cos(k s), 0).

    The paper's star orbit is radius 0.24, ratio 0.2, k = 4 (five points); its third
    circumnavigation orbit is radius 20, ratio 0.1, k = 3.
    """

    radius: float
    ratio: float
    k: float
    period = TAU

    def jet(self, s, xp):
        r, a, k = self.radius, self.ratio, self.k
        c, sn = xp.cos(s), xp.sin(s)
        ck, sk = xp.cos(k * s), xp.sin(k * s)
        z = _zero(s)
        p = (r * (c + a * sk), r * (sn + a * ck), z)
        dp = (r * (-sn + a * k * ck), r * (c - a * k * sk), z)
        ddp = (r * (-c - a * k * k * sk), r * (-sn - a * k * k * ck), z)
        return p, dp, ddp


class _Radial:
    """r(s) and its derivatives for polar curves."""

    def jet(self, s, xp):
        raise NotImplementedError


@dataclass(frozen=True)
class RadiusExpression(_Radial):
    expression: Expression1D

    def jet(self, s, xp):
        return self.expression.jet(xp)(s)


@dataclass(frozen=True)
class RoseRadius(_Radial):
    """r = a cos(k s)."""

    a: float
    k: float

    def jet(self, s, xp):
        c, sn = xp.cos(self.k * s), xp.sin(self.k * s)
        return self.a * c, -self.a * self.k * sn, -self.a * self.k * self.k * c


@dataclass(frozen=True)
class LimaconRadius(_Radial):
    """r = b + a cos s."""

    a: float
    b: float

    def jet(self, s, xp):
        c, sn = xp.cos(s), xp.sin(s)
        return self.b + self.a * c, -self.a * sn, -self.a * c


@dataclass(frozen=True)
class Polar(Curve):
    """p = r(s) (cos s, sin s, 0) for a radius function r(s)."""

    radius: _Radial
    period = TAU

    def jet(self, s, xp):
        r, dr, ddr = self.radius.jet(s, xp)
        c, sn = xp.cos(s), xp.sin(s)
        z = _zero(s)
        p = (r * c, r * sn, z)
        dp = (dr * c - r * sn, dr * sn + r * c, z)
        ddp = (ddr * c - 2.0 * dr * sn - r * c, ddr * sn + 2.0 * dr * c - r * sn, z)
        return p, dp, ddp


@dataclass(frozen=True)
class Lissajous(Curve):
    """p_j = amplitude_j sin(frequency_j s + phase_j) for j = x, y, z (z amplitude 0 in 2D)."""

    amplitude: tuple[float, float, float]
    frequency: tuple[float, float, float]
    phase: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "planar", self.amplitude[2] == 0.0)
        freqs = [f for f, a in zip(self.frequency, self.amplitude, strict=True) if a != 0.0]
        if freqs and all(float(f).is_integer() for f in freqs):
            object.__setattr__(self, "period", TAU)

    def jet(self, s, xp):
        p, dp, ddp = [], [], []
        for a, f, ph in zip(self.amplitude, self.frequency, self.phase, strict=True):
            sn, c = xp.sin(f * s + ph), xp.cos(f * s + ph)
            p.append(a * sn)
            dp.append(a * f * c)
            ddp.append(-a * f * f * sn)
        return tuple(p), tuple(dp), tuple(ddp)


@dataclass(frozen=True)
class ExpressionCurve(Curve):
    """Each component a user expression in s, e.g. x = "20*(cos(s) + 0.1*sin(3*s))"."""

    x: Expression1D
    y: Expression1D
    z: Expression1D
    period: float | None = None
    planar: bool = field(init=False, default=True)

    def __post_init__(self):
        object.__setattr__(self, "planar", self.z.text.strip() in ("0", "0.0"))

    def jet(self, s, xp):
        jx, jy, jz = (c.jet(xp)(s) for c in (self.x, self.y, self.z))
        return (jx[0], jy[0], jz[0]), (jx[1], jy[1], jz[1]), (jx[2], jy[2], jz[2])


def rotation_matrix(yaw: float, pitch: float, roll: float) -> tuple[tuple[float, ...], ...]:
    """R = Rz(yaw) Ry(pitch) Rx(roll), radians; entries within 1e-15 of 0 or 1 are snapped."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    R = ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
         (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
         (-sp, cp * sr, cp * cr))
    return tuple(tuple(round(v) if abs(v - round(v)) < 1e-15 else v for v in row) for row in R)


@dataclass(frozen=True)
class Transformed(Curve):
    """p = offset + scale * R p_base(s): moves, scales and turns any curve."""

    base: Curve
    rotation: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    scale: float = 1.0
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "period", self.base.period)
        rows_z = self.rotation[2]
        z_stays_zero = self.base.planar and rows_z[0] == 0.0 and rows_z[1] == 0.0
        object.__setattr__(self, "planar", z_stays_zero and self.offset[2] == 0.0)

    def _apply(self, v, with_offset):
        out = []
        for j, row in enumerate(self.rotation):
            comp = 0.0
            for r, c in zip(row, v, strict=True):
                if r:  # rotations by multiples of 90 degrees have exact zeros
                    comp = comp + (self.scale * r) * c
            out.append(comp + self.offset[j] if with_offset else comp)
        return tuple(out)

    def jet(self, s, xp):
        p, dp, ddp = self.base.jet(s, xp)
        return self._apply(p, True), self._apply(dp, False), self._apply(ddp, False)

    def select(self, index):
        base = self.base.select(index)
        return self if base is self.base else Transformed(base, self.rotation, self.scale, self.offset)


@dataclass(frozen=True)
class TargetPosition(Curve):
    """f = the target's position as a robot estimates it; set per time step by the runtime.

    Not a function of w1, so f' = f'' = 0 and w1 drives nothing; the target's estimated velocity
    enters the field as a separate feed-forward term (see :func:`dgvf.core.field.guiding_field`).
    """

    def jet(self, s, xp):
        raise TypeError("the target's position is supplied by the runtime, not evaluated from w1")


@dataclass(frozen=True)
class Stacked(Curve):
    """Consecutive robot slices each on their own curve, evaluated as one (the simulator's merge
    of groups that differ only in their curves): parts[k] covers the next sizes[k] robots."""

    parts: tuple[Curve, ...]
    sizes: tuple[int, ...]

    def __post_init__(self):
        object.__setattr__(self, "planar", all(p.planar for p in self.parts))

    def jet(self, s, xp):
        import numpy as np

        out = np.empty((3, 3, len(s)))  # (p, dp, ddp) x (x, y, z) x robots
        start = 0
        for part, size in zip(self.parts, self.sizes, strict=True):
            jet = part.jet(s[start:start + size], xp)
            for d in range(3):
                for j in range(3):
                    out[d, j, start:start + size] = jet[d][j]  # scalars broadcast here
            start += size
        return tuple(tuple(out[d, j] for j in range(3)) for d in range(3))

    def select(self, index):
        for part, size in zip(self.parts, self.sizes, strict=True):
            if index < size:
                return part.select(index)
            index -= size
        raise IndexError(index)
