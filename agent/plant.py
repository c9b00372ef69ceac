"""One robot's closed loop: its (simulated) plant and virtual coordinates under the field.

The same Dynamics, integrators and error control as the simulator (dgvf.core.models,
dgvf.core.integrate), on Python floats. A real robot would replace the plant half: read its pose,
send v and omega; the field and the virtual coordinates stay as they are here.
"""

from __future__ import annotations

import math

from dgvf.core.backend import SCALAR
from dgvf.core.field import coordination
from dgvf.core.integrate import Stepper, make_stepper
from dgvf.core.scalar_step import ScalarSplitStep
from dgvf.core.scenario.build import Scenario


class ClosedLoop:
    def __init__(self, scenario: Scenario, i: int, table, target=None):
        self.dyn = scenario.robot_dynamics(i)
        self.n = scenario.n
        self.y = scenario.initial_state(i)
        self.ref = (scenario.w1_ref[i], scenario.w2_ref[i])
        self.table = table
        self.target = target  # callable t -> (p_hat, v_hat or None), or None for a path
        ig = scenario.spec.integration
        g = scenario.spec.gains
        self.kc = (g.kc1, g.kc2)
        dyn = self.dyn
        implicit = dyn.model.exact_transport
        h0 = min(1e-3, ig.max_step)
        if implicit and dyn.model.v_max == math.inf:
            # The fused scalar split step: the same arithmetic, ~4x faster (dgvf/scalar_step.py).
            fused = ScalarSplitStep(dyn, self.ref, ig.atol, ig.rtol)
            fused.neighbours = table.sums_at
            fused.target = self._target
            self.stepper = Stepper(fused, lambda y, est, err: err, order=1, h=h0, h_max=ig.max_step)
            return
        rates = dyn.relaxation_rates if implicit else dyn.rates
        self.stepper = make_stepper(
            implicit,
            lambda t, y, dt: dyn.transport(y, dt, self._target(t), SCALAR),
            lambda t, y: rates(y, *self.coordination(t, y), self._target(t), SCALAR),
            lambda y, fld, a: dyn.solver(fld, self.table.active, a, SCALAR),
            lambda y, est, fld: dyn.step_error(y, est, fld, ig.atol, ig.rtol, SCALAR),
            h=h0, h_max=ig.max_step)

    def _target(self, t):
        return None if self.target is None else self.target(t)

    def coordination(self, t: float, y: tuple) -> tuple[float, float]:
        """c1, c2 at time t from the neighbours' values predicted to t (dgvf.core.field.coordination)."""
        n = self.n
        nb1, nb2 = self.table.values_at(t)
        return (coordination(y[n + 1], self.ref[0], nb1, self.kc[0]),
                coordination(y[n + 2], self.ref[1], nb2, self.kc[1]))

    def advance(self, t0: float, t1: float) -> int:
        """Integrate from t0 to t1; returns the number of steps taken."""
        before = self.stepper.steps
        self.y = self.stepper.advance(t0, self.y, t1)
        return self.stepper.steps - before

    def rates(self, t: float) -> tuple:
        c1, c2 = self.coordination(t, self.y)
        return self.dyn.rates(self.y, c1, c2, self._target(t), SCALAR)[0]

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
