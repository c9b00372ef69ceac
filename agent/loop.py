"""One robot's closed loop: its plant and virtual coordinates w = (w1, ..., w_m) under the field.

The same Dynamics, integrators and error control as the simulator (dgvf.core.models,
dgvf.core.integrate), on Python floats. With the internal plant this integrates the robot too;
with an external plant (a real robot, or `dgvf plant`) the robot's measured pose replaces the
integrated one at every tick (``measure``), the field's command at that pose goes to the robot
(``command``), and the integration only carries w (and a prediction of the pose) to the next tick.

A robot that hears a pinned target adds the directed edge from the target's own parameter
w1_L(t) to its w1 consensus (dgvf.core.field.coordination); when the target is silent the edge
is left out, like a silent neighbour.

The loop is guarded: a step that fails (a step size that collapses, a math domain error) or
leaves the bounds of dgvf.core.limits (a position outside the workspace, a coordinate outside
its range, anything not finite) is refused; the robot holds its last good state, the event is
counted and reported in telemetry, and the next tick tries again. No input can end the process.
"""

from __future__ import annotations

import math

from dgvf.core.backend import SCALAR
from dgvf.core.field import coordination_sum
from dgvf.core.integrate import Stepper, make_stepper
from dgvf.core.limits import Limits
from dgvf.core.scalar_step import ScalarSplitStep
from dgvf.core.scalar_unicycle import ScalarUnicycleRates
from dgvf.core.scenario import Scenario


class ClosedLoop:
    def __init__(self, scenario: Scenario, i: int, table, target=None, limits: Limits | None = None,
                 leader=None):
        self.y = scenario.initial_state(i)
        self.table = table
        self.target = target  # callable t -> (p_hat, v_hat or None), or None for a path
        self.leader = leader  # callable t -> w1_L(t) or None (silent), for a robot that hears it
        self.limits = limits
        self._heard_leader = False    # the leader was in the last coordination terms
        self.holding = False          # the guard refused the last step
        self.guard_events = 0
        self.last_problem = ""
        self.phase = (0.0,) * scenario.m  # w_k's nominal value is w_k*' t + w*_k + phase_k
        self._configure(scenario, i)

    def reconfigure(self, scenario: Scenario, i: int, phase: tuple[float, ...], limits: Limits | None) -> None:
        """A live reconfiguration (dgvf.runtime.reconfig): the new references, speeds, curves and
        gains from now on; the state goes on from where it is."""
        self.phase, self.limits = tuple(phase), limits
        self._configure(scenario, i)

    def _configure(self, scenario: Scenario, i: int) -> None:
        self.dyn = dyn = scenario.robot_dynamics(i)
        self.n, self.m = scenario.n, scenario.m
        self.ref = scenario.references(i)
        self.speeds = scenario.speeds
        self.kc = scenario.kc
        table, leader = self.table, self.leader
        self.kc_leader = scenario.leader_gain(i) if leader is not None else 0.0
        ig = scenario.spec.integration
        implicit = dyn.model.exact_transport
        self.h0 = min(1e-3, ig.max_step)
        self.fused_rates = None  # (t, y) -> the full derivative, where a fused form exists
        fused = None
        if implicit and dyn.model.v_max == math.inf:
            # The fused scalar split step: the same arithmetic, faster (dgvf/core/scalar_step.py).
            fused = ScalarSplitStep(dyn, self.ref, ig.atol, ig.rtol, leader_gain=self.kc_leader)
            self.fused_rates = fused.rates
            self.stepper = Stepper(fused, lambda y, est, err: err, order=1, h=self.h0, h_max=ig.max_step)
        elif not implicit:
            # A unicycle: Dormand-Prince on the fused derivative (dgvf/core/scalar_unicycle.py).
            fused = ScalarUnicycleRates(dyn, self.ref, leader_gain=self.kc_leader)
            self.fused_rates = lambda t, y: fused(t, y)[0]
            self.stepper = make_stepper(
                False, None, fused, None,
                lambda y, est, fld: dyn.step_error(y, est, fld, ig.atol, ig.rtol, SCALAR),
                h=self.h0, h_max=ig.max_step)
        if fused is not None:
            fused.neighbours = table.sums_at
            fused.target = self._target
            fused.leader = self._leader if leader is not None else None
            return
        # single integrators with a speed limit: the generic split step
        self.stepper = make_stepper(
            True,
            lambda t, y, dt: dyn.transport(y, dt, self._target(t), SCALAR),
            lambda t, y: dyn.relaxation_rates(y, self.coordination(t, y), self._target(t), SCALAR),
            lambda y, fld, a: dyn.solver(fld, self.table.active, a, SCALAR,
                                         leader_gain=self.kc_leader if self._heard_leader else None),
            lambda y, est, fld: dyn.step_error(y, est, fld, ig.atol, ig.rtol, SCALAR),
            h=self.h0, h_max=ig.max_step)

    def _target(self, t):
        return None if self.target is None else self.target(t)

    def _leader(self, t):
        return None if self.leader is None else self.leader(t)

    def coordination(self, t: float, y: tuple) -> tuple[float, ...]:
        """(c_1, ..., c_m) at time t from the neighbours' values predicted to t (and the leader's
        on w1)."""
        n = self.n
        d, S = self.table.sums_at(t)
        leader = self._leader(t)
        self._heard_leader = leader is not None
        return tuple(coordination_sum(y[n + 1 + k], self.ref[k], d, S[k], self.kc[k],
                                      leader if k == 0 else None, self.kc_leader)
                     for k in range(self.m))

    def problem(self, y: tuple, t: float) -> str | None:
        """Why the state y at time t is unacceptable, or None."""
        if not all(map(math.isfinite, y)):
            return "not finite"
        lim = self.limits
        if lim is None:
            return None
        n = self.n
        if not lim.inside(y[:n], margin=lim.orbit_reach + 1.0):
            return "outside the workspace"
        for k, w in enumerate(y[n + 1:]):  # every tick: plain indexing, no zip
            if abs(w - self.speeds[k] * t - self.ref[k] - self.phase[k]) > lim.w_deviation[k]:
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

    def _rates(self, t: float) -> tuple | None:
        try:
            if self.fused_rates is not None:  # the same derivative without building a Field
                F = self.fused_rates(t, self.y)
            else:
                F = self.dyn.rates(self.y, self.coordination(t, self.y), self._target(t), SCALAR)[0]
        except (ArithmeticError, ValueError):
            return None
        return F if all(math.isfinite(c) for c in F) else None

    def rates(self, t: float) -> tuple:
        """The state derivative now (telemetry); zeros where it cannot be evaluated."""
        F = self._rates(t)
        return F if F is not None else (0.0,) * len(self.y)

    def command(self, t: float) -> tuple[float, ...] | None:
        """What the robot should do now: a unicycle's (v, omega[, z']), a single integrator's
        velocity; None where the field cannot be evaluated (the caller stops the robot)."""
        F = self._rates(t)
        n = self.n
        if F is None:
            return None
        if self.dyn.model.exact_transport:
            return tuple(F[:n])
        v = math.hypot(F[0], F[1])  # the model's x' = v (cos theta, sin theta)
        return (v, F[n]) if n == 2 else (v, F[n], F[2])

    def measure(self, p: tuple[float, ...], theta: float) -> None:
        """The robot's measured pose replaces the integrated one (external plant)."""
        n = self.n
        self.y = (*p, theta if not self.dyn.model.exact_transport else self.y[n], *self.y[n + 1:])

    def join(self, t: float) -> bool:
        """Start from the neighbours' consensus instead of the file's w (a late start or restart)."""
        values = self.table.values_at(t)
        if not values[0]:
            return False
        n = self.n
        w = tuple(self.ref[k] + sum(wj - r for wj, r in values[k]) / len(values[k]) for k in range(self.m))
        self.y = (*self.y[:n + 1], *w)
        return True

    def resume(self, y: tuple, t: float) -> bool:
        """Take the plant's state at time t from an earlier incarnation's record (agent/resume.py)."""
        if len(y) != len(self.y) or self.problem(tuple(y), t) is not None:
            return False
        self.y = tuple(y)
        return True
