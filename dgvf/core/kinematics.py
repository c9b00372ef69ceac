"""How a robot moves under a command held constant: the one definition the plant (which moves the
robots) and the agent (which predicts its robot's pose from the commands it sent) share.

A unicycle's command is (v, omega) or, in 3D, (v, omega, z'); a single integrator's is its
velocity. Held for dt, a unicycle moves on the exact arc of constant (v, omega); a single
integrator in a straight line. Plain Python floats (no numpy): robot processes use this.
"""

from __future__ import annotations

import math


def _clip(v: float, limit: float) -> float:
    return max(-limit, min(limit, v))


def saturate(u: tuple[float, ...], unicycle: bool, v_max: float = math.inf, omega_max: float = math.inf,
             climb_max: float = math.inf) -> tuple[float, ...]:
    """The command a robot with these limits executes: a unicycle clips each input, a single
    integrator scales its velocity down to v_max (keeping its direction)."""
    if unicycle:
        out = [_clip(u[0], v_max), _clip(u[1], omega_max)]
        if len(u) == 3:
            out.append(_clip(u[2], climb_max))
        return tuple(out)
    speed = math.sqrt(sum(c * c for c in u))
    scale = min(1.0, v_max / speed) if speed > 0 else 1.0
    return tuple(c * scale for c in u)


def move(x: tuple[float, ...], theta: float, u: tuple[float, ...], dt: float,
         unicycle: bool) -> tuple[tuple[float, ...], float]:
    """The pose (x, theta) after holding command u for dt."""
    if not unicycle:
        return tuple(c + uc * dt for c, uc in zip(x, u, strict=True)), theta
    v, w = u[0], u[1]
    if abs(w) > 1e-9:
        px = x[0] + v / w * (math.sin(theta + w * dt) - math.sin(theta))
        py = x[1] - v / w * (math.cos(theta + w * dt) - math.cos(theta))
    else:
        px, py = x[0] + v * dt * math.cos(theta), x[1] + v * dt * math.sin(theta)
    th = theta + w * dt
    th = math.atan2(math.sin(th), math.cos(th))
    return ((px, py, x[2] + u[2] * dt) if len(x) == 3 else (px, py)), th


def command_between(x0: tuple[float, ...], theta0: float, x1: tuple[float, ...], theta1: float, dt: float,
                    unicycle: bool) -> tuple[float, ...]:
    """The command that, held for dt, moves a robot from (x0, theta0) to (x1, theta1): exactly for
    a single integrator; for a unicycle the arc that turns by theta1 - theta0 with the chord's
    length along its mid-heading (the end position exactly when the chord lies on that heading)."""
    if not unicycle:
        return tuple((b - a) / dt for a, b in zip(x0, x1, strict=True))
    turn = math.remainder(theta1 - theta0, 2 * math.pi)
    mid = theta0 + 0.5 * turn
    chord = (x1[0] - x0[0]) * math.cos(mid) + (x1[1] - x0[1]) * math.sin(mid)
    half = 0.5 * turn
    v = chord / dt * (half / math.sin(half) if abs(half) > 1e-9 else 1.0)
    out = (v, turn / dt)
    return (*out, (x1[2] - x0[2]) / dt) if len(x0) == 3 else out
