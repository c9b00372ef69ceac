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

Moving neighbours. With positions alone every neighbour is taken as standing still, so a robot
may move towards the one ahead of it only at the barrier's rate, even while that one moves away as
fast: a formation that travels (paper-formation's letters translate at 3 m/s) is held back. When
the sensor also reports the others' velocities v_j (motion capture does), each robot takes half of
the pair's slack from the present motion instead of from rest, as reciprocal velocity obstacles
do: with v_i its own velocity,

    -2 r_j . u >= -(gamma / 2) h_j - r_j . (v_i + v_j),

which for the two robots together is again 2 r_j . (u_j - u_i) >= -gamma h_j (with the mean of
their gammas), and which keeping the present velocity (u = v_i) satisfies whenever the pair's
present motion does (dh/dt = 2 r_j . (v_j - v_i) >= -gamma h_j). Robots in a rigid formation
then keep their common motion. The price: each relies on the other going on as it moves, and a
robot that stops (no fresh pose, a watchdog, a unicycle that cannot turn as asked) breaks that
for up to one horizon. So a pair shares from its present motion only

- while its motion keeps the barrier, at the scenario's gamma, and
- while its gap beyond the kept distance leaves room for either robot to stop within one
  nominal horizon (``stop_horizon``: the sensing period, the latency and the control period),
  at the speed at which the other would then close in: |r_j| - keep >= stop_horizon
  max(0, r_j . v_i, -r_j . v_j) / |r_j|;

otherwise it uses the rule from rest, which pushes it back inside and always allows a stop.
Both robots must decide alike, so both tests use only what both know: the scenario's constants
and the sensor's own measurements of the two robots (its relative position, both velocities).

Sampled data. That condition holds in continuous time; a robot acts on a sensed position that is
already ``age`` old, through an actuation latency, and holds each command for a period, so a
command is in force up to a horizon tau = age + latency + period after the positions it was
computed from. Two guards make the guarantee hold at that rate (docs/real-robots.md):

- the rate: gamma is lowered to at most KAPPA / tau, so that over one horizon the two robots
  together close at most a quarter of the barrier's h / d, about half of the gap d - D (near
  the boundary the allowed closing speed is gamma (d^2 - D^2) / (2 d) for the pair);
- the speed: a robot just outside the sensing range R is invisible until the next sample, so
  every robot's speed is capped at (R - keep) / (4 tau), keep the distance kept between the
  filtered points (D, or D + 2 lookahead for unicycles): an unseen pair closes at most half of
  R - keep before both filters see it.

A robot cannot always do what the filter asks: a unicycle's turn rate is limited, and turning the
point sideways at speed s takes omega = s / lookahead. ``unicycle`` then keeps the clipped
omega and chooses the speed v in the interval where every constraint still holds, or stops
(v = omega = 0), which satisfies every constraint from rest while no pair is closer than D
(b_j <= 0).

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

# gamma tau at most this: over one horizon a pair closes at most about half its gap to D
KAPPA = 0.5


def horizon(age: float, latency: float, period: float) -> float:
    """How long after the sensed positions a command is in force: their age, the actuation
    latency, and the period the command is held for."""
    return max(0.0, age) + latency + period


@dataclass(frozen=True)
class Filtered:
    u: tuple[float, ...]       # the safe command (a velocity, m/s)
    active: int                # constraints that bound it
    nearest: float             # m, the closest sensed robot (inf: none)
    sidestep: bool             # the deadlock tie-break was used
    rows: tuple = ()           # the constraints (a_j, b_j) it satisfies
    cap: float = math.inf      # m/s, the speed cap it was computed under


def _dot(a, b) -> float:
    return sum(x * y for x, y in zip(a, b, strict=True))


@dataclass(frozen=True)
class SafetyFilter:
    distance: float            # m, D: no two robots closer than this
    gamma: float = 2.0         # 1/s, how fast a robot may approach the boundary
    lookahead: float = 0.0     # m, unicycles: filter the point this far ahead
    sensing_range: float = math.inf  # m, R: the robots beyond it are not seen
    passes: int = 100          # Hildreth passes at most (nearly parallel rows converge slowly: 30 left 1e-5)
    sidestep: float = 0.2      # fraction of the nominal speed used to break a deadlock
    stop_horizon: float = 0.0  # s, a pair shares from its motion only with room to stop within it

    @property
    def keep(self) -> float:
        """The distance kept between the filtered points."""
        return self.distance + 2.0 * self.lookahead

    def rate(self, horizon: float) -> float:
        """gamma for commands in force ``horizon`` seconds after the positions they use."""
        return min(self.gamma, KAPPA / horizon) if horizon > 0 else self.gamma

    def speed_cap(self, horizon: float) -> float:
        """The fastest a robot may go when it sees only ``sensing_range`` around it."""
        if horizon <= 0 or math.isinf(self.sensing_range):
            return math.inf
        return max(0.0, self.sensing_range - self.keep) / (4.0 * horizon)

    def constraints(self, others: list[tuple[float, ...]], gamma: float | None = None,
                    own: tuple[float, ...] | None = None, theirs: list | None = None
                    ) -> list[tuple[tuple[float, ...], float]]:
        """The rows (a_j, b_j) of a_j . u >= b_j: from rest, or, for the robots whose velocity
        ``theirs[j]`` is known (and with ``own``, this robot's), from the present motion."""
        D2 = self.keep * self.keep
        g = self.gamma if gamma is None else gamma
        rows = []
        for j, r in enumerate(others):
            h = _dot(r, r) - D2
            b = -0.5 * g * h
            vj = theirs[j] if theirs is not None and own is not None else None
            if vj is not None and self._shares(r, h, own, vj):
                b -= _dot(r, own) + _dot(r, vj)
            rows.append((tuple(-2.0 * c for c in r), b))
        return rows

    def _shares(self, r, h: float, own, vj) -> bool:
        """Whether the pair shares from its present motion: it keeps the barrier, and its gap
        leaves room for either robot to stop (the same answer on both sides)."""
        half_h_dot = _dot(r, vj) - _dot(r, own)
        if self.gamma * h + 2.0 * half_h_dot < 0.0:
            return False
        # if one stops, the other closes in at its own speed towards it: ours along r, theirs against
        d = math.sqrt(_dot(r, r))
        approach = max(0.0, _dot(r, own), -_dot(r, vj)) / d if d > 0.0 else math.inf
        return d - self.keep >= self.stop_horizon * approach

    def __call__(self, u_nom: tuple[float, ...], others: list[tuple[float, ...]], horizon: float = 0.0,
                 own: tuple[float, ...] | None = None, theirs: list | None = None) -> Filtered:
        """The safe velocity for relative positions ``others`` of the sensed robots (same
        dimension as u_nom; for unicycles, of their lookahead points), for a command in force up
        to ``horizon`` seconds after they were sensed (0: continuous time). ``own`` is this
        robot's velocity and ``theirs`` the others' (None where unknown) when they were sensed."""
        nearest = min((math.sqrt(_dot(r, r)) for r in others), default=math.inf)
        cap = self.speed_cap(horizon)
        nominal = math.sqrt(_dot(u_nom, u_nom))
        if nominal > cap:   # the cap bounds what the field asks; the rows may still ask more
            u_nom = tuple(c * cap / nominal for c in u_nom)
            nominal = cap
        rows = [(a, b) for a, b in self.constraints(others, self.rate(horizon), own, theirs) if _dot(a, a) > 0.0]
        u, lam = self._solve(list(u_nom), rows)
        active = sum(1 for x in lam if x > 0.0)
        speed = math.sqrt(_dot(u, u))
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
        return Filtered(tuple(u), sum(1 for x in lam if x > 0.0), nearest, sidestep, tuple(rows), cap)

    def unicycle(self, out: Filtered, theta: float, v_max: float = math.inf, omega_max: float = math.inf,
                 climb_max: float = math.inf) -> tuple[float, ...]:
        """A unicycle's (v, omega[, z']) that moves its lookahead point as ``out`` asks, within
        the robot's limits; where a limit binds, the speed in the interval where every
        constraint of ``out`` still holds (a stop, at worst)."""
        la = self.lookahead
        v, w = point_to_unicycle(out.u[0], out.u[1], theta, la)
        z = out.u[2] if len(out.u) == 3 else None
        if abs(w) <= omega_max and abs(v) <= v_max and (z is None or abs(z) <= climb_max):
            return (v, w) if z is None else (v, w, z)
        c, s = math.cos(theta), math.sin(theta)
        heading = (c, s, 0.0)
        z_clipped = None if z is None else max(-climb_max, min(climb_max, z))
        for w_try, z_try in ((max(-omega_max, min(omega_max, w)), z_clipped),
                             (0.0, None if z is None else 0.0)):
            turn = (-s * la * w_try, c * la * w_try, z_try or 0.0)   # the point's motion at v = 0
            lo = -min(v_max, out.cap)
            hi = -lo
            for a, b in out.rows:
                alpha = _dot(a, heading[:len(a)])
                beta = b - _dot(a, turn[:len(a)])
                if alpha > 0.0:
                    lo = max(lo, beta / alpha)
                elif alpha < 0.0:
                    hi = min(hi, beta / alpha)
                elif beta > 0.0:
                    lo = math.inf
            if lo <= hi:
                v_ok = max(lo, min(hi, v))
                return (v_ok, w_try) if z is None else (v_ok, w_try, z_try)
        return (0.0, 0.0) if z is None else (0.0, 0.0, 0.0)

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


def point_velocity(v: tuple[float, ...], omega: float, theta: float, lookahead: float) -> tuple[float, ...]:
    """The velocity of a unicycle's lookahead point, from its centre's velocity v (world frame),
    its turn rate and heading: v + lookahead omega (-sin theta, cos theta)."""
    return (v[0] - lookahead * omega * math.sin(theta), v[1] + lookahead * omega * math.cos(theta), *v[2:])


def point_to_unicycle(ux: float, uy: float, theta: float, lookahead: float) -> tuple[float, float]:
    """(v, omega) that move the lookahead point at (ux, uy): the inverse of unicycle_to_point."""
    c, s = math.cos(theta), math.sin(theta)
    return ux * c + uy * s, (-ux * s + uy * c) / lookahead
