"""The closed loop's derivative for one unicycle on Python floats: the robot process's fast path.

Dynamics.rates (dgvf.core.field.guiding_field and dgvf.core.models.Unicycle.motion) with the
coordination from the neighbours' sums: the field from dgvf.core.scalar_step.scalar_field (shared
with the single integrator's fused step), the heading law written out as loops over the axes and
behaviours, without the tuples and zips of every intermediate.
Dormand-Prince evaluates it six times a step, and a unicycle agent's tick was twenty times a
single integrator's; tests/test_scalar_unicycle.py proves the two agree to rounding on random
states, 2D and 3D, m = 2 to 4, both heading laws, with limits, a tracked target and a leader.
"""

from __future__ import annotations

import math

from dgvf.core.field import Field
from dgvf.core.models import Dynamics, Unicycle
from dgvf.core.scalar_step import scalar_field

_TINY = 1e-12  # as dgvf.core.models


class ScalarUnicycleRates:
    """``rates(t, y) -> (F, Field)``: the full derivative (x', theta', w_1', ..., w_m') and the
    field, for FirstSameAsLast and the model's error norm.

    ``ref`` holds the robot's m reference offsets w*_k,i. Set before use, as for
    dgvf.core.scalar_step.ScalarSplitStep: ``neighbours`` (t -> (d, S)), ``target``
    (t -> (p_hat, v_hat or None)) when f_1 is the target, ``leader`` (t -> w1_L(t) or None)
    with ``leader_gain`` kc_L for a robot that hears a pinned target.
    """

    def __init__(self, dyn: Dynamics, ref: tuple, leader_gain: float = 0.0):
        if not isinstance(dyn.model, Unicycle):
            raise ValueError("the fused unicycle rates are for unicycles")
        if len(ref) != dyn.m:
            raise ValueError(f"{len(ref)} reference offsets for {dyn.m} virtual coordinates")
        self.dyn = dyn
        self.ref = tuple(ref)
        self.leader_gain = leader_gain
        self.neighbours = None
        self.target = None
        self.leader = None

    def __call__(self, t: float, y: tuple) -> tuple[tuple, Field]:
        dyn = self.dyn
        n, m, speeds, k = dyn.n, dyn.m, dyn.speeds, dyn.k
        model = dyn.model
        target = self.target(t) if dyn.curves[0] is None else None
        d, S = self.neighbours(t)
        w_leader = self.leader(t) if self.leader is not None else None
        fld, dw, v_ff = scalar_field(dyn, self.ref, self.leader_gain, y, target, d, S, w_leader)
        chi_x, der, der2 = fld.chi_x, fld.d, fld.dd
        # Unicycle.motion
        theta = y[n]
        cx, cy = chi_x[0], chi_x[1]
        speed = math.sqrt(cx * cx + cy * cy)
        safe = max(speed, _TINY)
        v = min(speed, model.v_max) if model.v_max < math.inf else speed
        dx = [v * math.cos(theta), v * math.sin(theta)]
        if n == 3:
            dz = v * chi_x[2] / safe
            dx.append(max(-model.climb_max, min(model.climb_max, dz)) if model.climb_max < math.inf else dz)
        a = math.atan2(cy, cx) - theta
        omega = model.k_theta * math.atan2(math.sin(a), math.cos(a))
        if model.heading_law == "feed_forward":
            # theta_d' = (chi_x chi_y' - chi_y chi_x') / |chi_xy|^2 in x and y, with
            # chi' = sum_k w_k*' f_k'' w_k' - K (x' - sum_k f_k' w_k' - v_T)
            rate = []
            for j in range(2):
                phi_rate = dx[j] - der[0][j] * dw[0] - der[1][j] * dw[1]
                turn = speeds[0] * der2[0][j] * dw[0] + speeds[1] * der2[1][j] * dw[1]
                for q in range(2, m):
                    phi_rate = phi_rate - der[q][j] * dw[q]
                    turn = turn + speeds[q] * der2[q][j] * dw[q]
                if v_ff is not None:
                    phi_rate = phi_rate - v_ff[j]
                rate.append(turn - k[j] * phi_rate)
            omega = omega + (cx * rate[1] - cy * rate[0]) / (safe * safe)
        if model.omega_max < math.inf:
            omega = max(-model.omega_max, min(model.omega_max, omega))
        return (*dx, omega, *dw), fld
