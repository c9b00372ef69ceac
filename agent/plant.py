"""One robot's closed loop: its (simulated) plant and virtual coordinates under the field.

The same Dynamics, integrators and error control as the simulator (dgvf.core.models,
dgvf.core.integrate), on Python floats. A real robot would replace the plant half: read its pose,
send v and omega; the field and the virtual coordinates stay as they are here.

The loop is guarded: a step that fails (a step size that collapses, a math domain error) or
leaves the bounds of dgvf.core.limits (a position outside the workspace, a coordinate outside
its range, anything not finite) is refused; the robot holds its last good state, the event is
counted and reported in telemetry, and the next tick tries again. No input can end the process.
"""

from __future__ import annotations

import math

from dgvf.core.backend import SCALAR
from dgvf.core.field import coordination
from dgvf.core.integrate import Stepper, make_stepper
from dgvf.core.limits import Limits
from dgvf.core.scalar_step import ScalarSplitStep
from dgvf.core.scenario.build import Scenario


class ClosedLoop:
    def __init__(self, scenario: Scenario, i: int, table, target=None, limits: Limits | None = None):
        self.dyn = scenario.robot_dynamics(i)
        self.n = scenario.n
        self.y = scenario.initial_state(i)
        self.ref = (scenario.w1_ref[i], scenario.w2_ref[i])
        self.speeds = (self.dyn.w1_speed, self.dyn.w2_speed)
        self.table = table
        self.target = target  # callable t -> (p_hat, v_hat or None), or None for a path
        self.limits = limits
        self.holding = False          # the guard refused the last step
        self.guard_events = 0
        self.last_problem = ""
        ig = scenario.spec.integration
        g = scenario.spec.gains
        self.kc = (g.kc1, g.kc2)
        dyn = self.dyn
        implicit = dyn.model.exact_transport
        self.h0 = min(1e-3, ig.max_step)
        if implicit and dyn.model.v_max == math.inf:
            # The fused scalar split step: the same arithmetic, ~4x faster (dgvf/core/scalar_step.py).
            fused = ScalarSplitStep(dyn, self.ref, ig.atol, ig.rtol)
            fused.neighbours = table.sums_at
            fused.target = self._target
            self.stepper = Stepper(fused, lambda y, est, err: err, order=1, h=self.h0, h_max=ig.max_step)
            return
        rates = dyn.relaxation_rates if implicit else dyn.rates
        self.stepper = make_stepper(
            implicit,
            lambda t, y, dt: dyn.transport(y, dt, self._target(t), SCALAR),
            lambda t, y: rates(y, *self.coordination(t, y), self._target(t), SCALAR),
            lambda y, fld, a: dyn.solver(fld, self.table.active, a, SCALAR),
            lambda y, est, fld: dyn.step_error(y, est, fld, ig.atol, ig.rtol, SCALAR),
            h=self.h0, h_max=ig.max_step)

    def _target(self, t):
        return None if self.target is None else self.target(t)

    def coordination(self, t: float, y: tuple) -> tuple[float, float]:
        """c1, c2 at time t from the neighbours' values predicted to t (dgvf.core.field.coordination)."""
        n = self.n
        nb1, nb2 = self.table.values_at(t)
        return (coordination(y[n + 1], self.ref[0], nb1, self.kc[0]),
                coordination(y[n + 2], self.ref[1], nb2, self.kc[1]))

    def problem(self, y: tuple, t: float) -> str | None:
        """Why the state y at time t is unacceptable, or None."""
        if not all(math.isfinite(c) for c in y):
            return "not finite"
        lim = self.limits
        if lim is None:
            return None
        n = self.n
        if not lim.inside(y[:n], margin=lim.orbit_reach + 1.0):
            return "outside the workspace"
        for k, (s, r, bound) in enumerate(zip(self.speeds, self.ref, lim.w_deviation, strict=True)):
            if abs(y[n + 1 + k] - s * t - r) > bound:
                return f"w{k + 1} out of range"
        return None

    def advance(self, t0: float, t1: float) -> int:
        """Integrate from t0 to t1 (or hold, see the module's docstring); returns the steps taken."""
        before = self.stepper.steps
        try:
            y = self.stepper.advance(t0, self.y, t1)
            problem = self.problem(y, t1)
        except (ArithmeticError, ValueError) as e:  # FloatingPointError, ZeroDivisionError, domain errors
            problem = f"{type(e).__name__}: {e}"
        if problem is None:
            self.y = y
            self.holding = False
        else:
            self.guard_events += 1
            self.holding = True
            self.last_problem = problem
            self.stepper.h = self.h0  # start the next attempt from a small step
        return self.stepper.steps - before

    def rates(self, t: float) -> tuple:
        """The state derivative now (telemetry); zeros where it cannot be evaluated."""
        try:
            c1, c2 = self.coordination(t, self.y)
            F = self.dyn.rates(self.y, c1, c2, self._target(t), SCALAR)[0]
        except (ArithmeticError, ValueError):
            F = None
        return F if F is not None and all(math.isfinite(c) for c in F) else (0.0,) * len(self.y)

    def join(self, t: float) -> bool:
        """Start from the neighbours' consensus instead of the file's w (a late start or restart)."""
        nb1, nb2 = self.table.values_at(t)
        if not nb1:
            return False
        n = self.n
        w1 = self.ref[0] + sum(w - r for w, r in nb1) / len(nb1)
        w2 = self.ref[1] + sum(w - r for w, r in nb2) / len(nb2)
        self.y = (*self.y[:n + 1], w1, w2)
        return True

    def resume(self, y: tuple, t: float) -> bool:
        """Take the plant's state at time t from an earlier incarnation's record (agent/resume.py)."""
        if len(y) != len(self.y) or self.problem(tuple(y), t) is not None:
            return False
        self.y = tuple(y)
        return True
