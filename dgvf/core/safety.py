"""Collision avoidance from sensing: a control barrier function (CBF) safety filter per robot.

Robot i knows only the relative positions r_j = p_j - p_i of the robots its sensor sees (no
messages). Keeping every pair at least D apart means keeping h_j = |r_j|^2 - D^2 >= 0, and a
CBF enforces dh/dt >= -gamma h. With both robots filtering, each takes half (Wang, Ames and
Egerstedt, "Safety barrier certificates for collisions-free multirobot systems", IEEE T-RO 2017):

    -2 r_j . u >= -(gamma / 2) h_j        for every sensed robot j,

and the command closest to the field's nominal u_nom that satisfies them all solves the QP

    min |u - u_nom|^2   s.t.   a_j . u >= b_j,   a_j = -2 r_j,   b_j = -(gamma / 2) h_j.

It is solved by Hildreth's method (coordinate ascent on the dual; exact for one constraint in one
pass, a few passes for several). Unicycles are filtered at a point ``lookahead`` ahead of their
centre, which moves like a single integrator, (u_x, u_y) = (v cos th - l w sin th, v sin th +
l w cos th), with D grown by twice the lookahead so that the centres keep D apart.

Where convergence is lost (see docs/real-robots.md): the filter can only slow or turn a robot.
If two robots' formation places lie closer than D, they never reach them; and when a nominal
command points straight at another robot, the projection leaves nothing but a stop, and two
robots facing each other both stop: a deadlock. When the filter leaves less than a tenth of the
nominal speed while a constraint is active, it adds a sideways component (to the right of the
constraint's normal, the same rule for every robot, as drivers keep right) of a fifth of the
nominal speed, which respects that constraint and breaks the symmetry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Filtered:
    u: tuple[float, ...]       # the safe command (a velocity, m/s)
    active: int                # constraints that bound it
    nearest: float             # m, the closest sensed robot (inf: none)
    sidestep: bool             # the deadlock tie-break was used


def _dot(a, b) -> float:
    return sum(x * y for x, y in zip(a, b, strict=True))


@dataclass(frozen=True)
class SafetyFilter:
    distance: float            # m, D: no two robots closer than this
    gamma: float = 2.0         # 1/s, how fast a robot may approach the boundary
    lookahead: float = 0.0     # m, unicycles: filter the point this far ahead
    passes: int = 30           # Hildreth passes at most
    sidestep: float = 0.2      # fraction of the nominal speed used to break a deadlock

    @property
    def keep(self) -> float:
        """The distance kept between the filtered points."""
        return self.distance + 2.0 * self.lookahead

    def constraints(self, others: list[tuple[float, ...]]) -> list[tuple[tuple[float, ...], float]]:
        D2 = self.keep * self.keep
        return [(tuple(-2.0 * c for c in r), -0.5 * self.gamma * (_dot(r, r) - D2)) for r in others]

    def __call__(self, u_nom: tuple[float, ...], others: list[tuple[float, ...]]) -> Filtered:
        """The safe velocity for relative positions ``others`` of the sensed robots (same
        dimension as u_nom; for unicycles, of their lookahead points)."""
        nearest = min((math.sqrt(_dot(r, r)) for r in others), default=math.inf)
        rows = [(a, b) for a, b in self.constraints(others) if _dot(a, a) > 0.0]
        u, lam = self._solve(list(u_nom), rows)
        active = sum(1 for x in lam if x > 0.0)
        speed, nominal = math.sqrt(_dot(u, u)), math.sqrt(_dot(u_nom, u_nom))
        sidestep = False
        if active and nominal > 0.0 and speed < 0.1 * nominal:
            a = rows[max(range(len(rows)), key=lambda k: lam[k])][0]
            # to the right of the normal in the horizontal plane: (a_y, -a_x, 0)
            t = [a[1], -a[0]] + [0.0] * (len(a) - 2)
            norm = math.hypot(t[0], t[1])
            if norm > 0.0:
                push = [c + self.sidestep * nominal * tc / norm for c, tc in zip(u, t, strict=True)]
                u, lam = self._solve(push, rows)
                sidestep = True
        return Filtered(tuple(u), sum(1 for x in lam if x > 0.0), nearest, sidestep)

    def _solve(self, u: list[float], rows) -> tuple[list[float], list[float]]:
        """Hildreth: lambda_k <- max(0, lambda_k + (b_k - a_k . u) / |a_k|^2), u = u_nom + sum lambda_k a_k."""
        lam = [0.0] * len(rows)
        norms = [_dot(a, a) for a, _ in rows]
        for _ in range(self.passes):
            change = 0.0
            for k, (a, b) in enumerate(rows):
                new = max(0.0, lam[k] + (b - _dot(a, u)) / norms[k])
                d = new - lam[k]
                if d != 0.0:
                    lam[k] = new
                    for j in range(len(u)):
                        u[j] += d * a[j]
                    change = max(change, abs(d) * norms[k])
            if change < 1e-12:
                break
        return u, lam


def unicycle_point(x: float, y: float, theta: float, lookahead: float) -> tuple[float, float]:
    """The point ``lookahead`` ahead of a unicycle, which it moves like a single integrator."""
    return x + lookahead * math.cos(theta), y + lookahead * math.sin(theta)


def unicycle_to_point(v: float, omega: float, theta: float, lookahead: float) -> tuple[float, float]:
    c, s = math.cos(theta), math.sin(theta)
    return v * c - lookahead * omega * s, v * s + lookahead * omega * c


def point_to_unicycle(ux: float, uy: float, theta: float, lookahead: float) -> tuple[float, float]:
    """(v, omega) that move the lookahead point at (ux, uy): the inverse of unicycle_to_point."""
    c, s = math.cos(theta), math.sin(theta)
    return ux * c + uy * s, (-ux * s + uy * c) / lookahead
