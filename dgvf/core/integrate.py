"""Error-controlled integrators for the closed loop, chosen by the robot model.

The field is stiff: the path error decays at about k (1 + |f'|^2 + |g'|^2) (scenario 2: |f'| = 30,
so ~900 k; explicit Euler would need dt below ~2 ms), and far from the path it turns w at
|k phi f'| (40 m off a radius-30 circle: ~1200 rad/s).

Single integrators: exact transport + implicit relaxation (``split_step``). On the path the field
is the feed-forward, whose flow is known exactly (dgvf.core.models.Dynamics.transport), so each step is
split (Strang, second order):

    transport(h/2)   w += w*' h/2, x += f(w1 + w1*' h/2) - f(w1) + g(...) - g(...): phi unchanged
    relax(h)         the rest (-K phi, the w corrections, the coordination), zero on the path,
                     by the Rosenbrock W-method ROS2 at the midpoint time
    transport(h/2)

ROS2 (Verwer, Spee, Blom, Hundsdorfer, SIAM J. Sci. Comput. 20, 1999) is second order for *any*
matrix W and L-stable when W is the Jacobian; the model supplies a structured W with a
closed-form solve:

    (I - gamma h W) k1 = F(y),  (I - gamma h W) k2 = F(y + h k1) - 2 k1,
    y+ = y + 3/2 h k1 + 1/2 h k2,  gamma = 1 + 1/sqrt(2),

with the local error estimate h/2 (k1 + k2) of its embedded first-order solution. On the path
nothing is left to integrate, so steps grow to the maximum while the error stays at rounding.

Unicycles: the physical motion itself must be resolved (at 56 m/s on a radius-28 orbit), where
a second-order method with a first-order estimate takes needlessly small steps, while the
stiffness only caps an explicit step at a few ms. So fleets with unicycles use the explicit
Dormand-Prince 5(4) pair (``dopri_step``), whose fourth-order estimate matches the motion.

States are tuples of components (floats or arrays), as everywhere in the core.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

GAMMA = 1.0 + 1.0 / math.sqrt(2.0)


def split_step(t: float, y: tuple, h: float, transport: Callable, rates: Callable, solver: Callable):
    """transport(h/2), ROS2 relaxation(h), transport(h/2): returns (y+, error estimate, y_mid, aux).

    ``transport(t, y, dt)`` is the exact feed-forward flow; ``rates(t, y) -> (F, aux)`` the
    relaxation part; ``solver(y, aux, a)`` returns r -> (I - a W)^{-1} r with W built at y.
    """
    y = transport(t, y, 0.5 * h)
    tm = t + 0.5 * h
    F0, aux = rates(tm, y)
    solve = solver(y, aux, GAMMA * h)
    k1 = solve(F0)
    y1 = tuple(yi + h * ki for yi, ki in zip(y, k1, strict=True))
    F1, _ = rates(tm, y1)
    k2 = solve(tuple(fi - 2.0 * ki for fi, ki in zip(F1, k1, strict=True)))
    yb = tuple(yi + 1.5 * h * a + 0.5 * h * b for yi, a, b in zip(y, k1, k2, strict=True))
    est = tuple(0.5 * h * (a + b) for a, b in zip(k1, k2, strict=True))
    return transport(tm, yb, 0.5 * h), est, y, aux


# Dormand & Prince (1980) 5(4): nodes, stages, 5th-order weights, and (5th - 4th) error weights.
_DP_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0)
_DP_A = ((),
         (1 / 5,),
         (3 / 40, 9 / 40),
         (44 / 45, -56 / 15, 32 / 9),
         (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
         (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656))
_DP_B = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)
_DP_E = (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40)


def dopri_step(t: float, y: tuple, h: float, rates: Callable, first: tuple | None = None):
    """One Dormand-Prince 5(4) step: returns (y+, error estimate, y, aux of the first stage).

    ``first``: rates(t, y) as (F, aux) if the caller has it (see ``FirstSameAsLast``)."""
    return _dopri(t, y, h, rates, first)[:4]


def _dopri(t: float, y: tuple, h: float, rates: Callable, first: tuple | None):
    """dopri_step, and also rates(t + h, y+) as (F, aux): the next step's first stage.

    The tableau written out stage by stage, each stage's sum left to right (what sum() over the
    table's rows computed, zero weights skipped): the same bits, without a generator per
    component (a unicycle agent takes this step every tick)."""
    (a21,), (a31, a32), (a41, a42, a43), (a51, a52, a53, a54), (a61, a62, a63, a64, a65) = _DP_A[1:]
    b1, _, b3, b4, b5, b6 = _DP_B
    e1, _, e3, e4, e5, e6, e7 = _DP_E
    _, c2, c3, c4, c5, c6 = _DP_C
    k1, aux0 = first if first is not None else rates(t, y)
    k2 = rates(t + c2 * h, tuple(yj + h * (a21 * p) for yj, p in zip(y, k1, strict=True)))[0]
    k3 = rates(t + c3 * h, tuple(yj + h * (a31 * p + a32 * q)
                                 for yj, p, q in zip(y, k1, k2, strict=True)))[0]
    k4 = rates(t + c4 * h, tuple(yj + h * (a41 * p + a42 * q + a43 * r)
                                 for yj, p, q, r in zip(y, k1, k2, k3, strict=True)))[0]
    k5 = rates(t + c5 * h, tuple(yj + h * (a51 * p + a52 * q + a53 * r + a54 * s)
                                 for yj, p, q, r, s in zip(y, k1, k2, k3, k4, strict=True)))[0]
    k6 = rates(t + c6 * h, tuple(yj + h * (a61 * p + a62 * q + a63 * r + a64 * s + a65 * u)
                                 for yj, p, q, r, s, u in zip(y, k1, k2, k3, k4, k5, strict=True)))[0]
    y_new = tuple(yj + h * (b1 * p + b3 * r + b4 * s + b5 * u + b6 * v)
                  for yj, p, r, s, u, v in zip(y, k1, k3, k4, k5, k6, strict=True))
    last = rates(t + h, y_new)
    est = tuple(h * (e1 * p + e3 * r + e4 * s + e5 * u + e6 * v + e7 * w)
                for p, r, s, u, v, w in zip(k1, k3, k4, k5, k6, last[0], strict=True))
    return y_new, est, y, aux0, last


class FirstSameAsLast:
    """Dormand-Prince steps that reuse rates(t, y) where a step starts: after an accepted step
    its last stage is the next one's first (first same as last, 6 evaluations instead of 7), and
    a step retried after a rejection starts where the refused one did. ``forget()`` drops what it
    holds, for the stepper to call when the right-hand side may have changed (new target samples,
    new neighbour values between two calls of Stepper.advance). Same arithmetic, same results."""

    def __init__(self, rates: Callable):
        self.rates = rates
        self.held = None   # (t, y, (F, aux)) of rates(t, y), y by identity
        self._candidates = None  # what to hold after the last step: if accepted, if refused

    def forget(self) -> None:
        self.held = None

    def __call__(self, t: float, y: tuple, h: float):
        held = self.held
        first = held[2] if held is not None and held[0] == t and held[1] is y else None
        if first is None:
            first = self.rates(t, y)
        y_new, est, y_ref, aux0, last = _dopri(t, y, h, self.rates, first)
        # the next call starts at (t + h, y_new) if this step is accepted, else again at (t, y)
        self._candidates = ((t + h, y_new, last), (t, y, first))
        return y_new, est, y_ref, aux0

    def accepted(self, ok: bool) -> None:
        self.held = self._candidates[0 if ok else 1]


@dataclass
class Stepper:
    """Adaptive stepping to a requested time, with scaled local error ``error(...) <= 1``.

    ``step(t, y, h) -> (y+, est, y_ref, aux)`` is one of the steps above; ``error(y_ref, est,
    aux) -> float`` the model's error norm (dgvf.core.models.Dynamics.step_error), its largest value
    over the robots integrated together; ``order`` is the order of the error estimate (1 for
    ROS2's, 4 for Dormand-Prince's) and sets the controller's exponent.
    """

    step: Callable            # may also have forget() and accepted(ok), as FirstSameAsLast has
    error: Callable
    order: int
    h: float                  # current step (s), adapted
    h_max: float              # largest step (s)
    h_min: float = 1e-9
    steps: int = 0
    rejected: int = 0
    #: set after a rejected step, so a solver that reuses a Jacobian refreshes it
    last_rejected: bool = False

    def advance(self, t: float, y: tuple, t_end: float) -> tuple:
        exponent = 1.0 / (self.order + 1)
        forget, accepted = getattr(self.step, "forget", None), getattr(self.step, "accepted", None)
        if forget is not None:  # the right-hand side may have changed since the last call
            forget()
        while t < t_end - 1e-12:
            h = min(self.h, self.h_max, t_end - t)
            y_new, est, y_ref, aux = self.step(t, y, h)
            err = self.error(y_ref, est, aux)
            if not math.isfinite(err):
                err = 1e6
            factor = min(4.0, max(0.2, 0.9 * max(err, 1e-12) ** -exponent))
            self.last_rejected = err > 1.0
            if accepted is not None:
                accepted(err <= 1.0)
            if err <= 1.0:
                t += h
                y = y_new
                self.steps += 1
                if h == self.h or factor < 1.0:  # a step shortened to hit t_end keeps self.h
                    self.h = min(h * factor, self.h_max)
            else:
                self.rejected += 1
                self.h = h * factor
                if self.h < self.h_min:
                    raise FloatingPointError(
                        f"step size fell below {self.h_min:g} s at t = {t:.6g} s: the dynamics "
                        "are not resolvable (check gains and initial conditions)")
        return y


def make_stepper(implicit: bool, transport: Callable, rates: Callable, solver: Callable,
                 error: Callable, h: float, h_max: float) -> Stepper:
    """The split ROS2 stepper (single integrators) or Dormand-Prince (fleets with unicycles)."""
    if implicit:
        return Stepper(lambda t, y, dt: split_step(t, y, dt, transport, rates, solver),
                       error, order=1, h=h, h_max=h_max)
    return Stepper(FirstSameAsLast(rates), error, order=4, h=h, h_max=h_max)
