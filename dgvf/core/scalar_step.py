"""A fused split step for one single integrator on Python floats: the robot process's fast path.

The same arithmetic as dgvf.core.models.Dynamics (transport, relaxation_rates, solver, step_error)
composed by dgvf.core.integrate.split_step, written out without tuples, generators or closures, and
reusing curve evaluations between the transport and the relaxation. bench/agents.py showed the
need (the generic step took ~0.1 ms of a ~0.4 ms tick budget); tests/test_scalar_step.py proves
the two agree to rounding on random states.

The neighbours enter through c_m(w) = -kc_m (d (w - w*_i) - S_m), with d the number of neighbours
in the sum and S_m = sum_j (w_m,j(t) - w*_m,j) their predicted values at the step's midpoint time
(where split_step evaluates the relaxation).
"""

from __future__ import annotations

import math

from dgvf.core.backend import SCALAR as _SCALAR
from dgvf.core.integrate import GAMMA
from dgvf.core.models import Dynamics


class ScalarSplitStep:
    """``step(t, y, h) -> (y+, est, y_mid, err)`` for Stepper, with ``err`` already scaled."""

    def __init__(self, dyn: Dynamics, ref: tuple[float, float], atol: float, rtol: float):
        if not dyn.model.exact_transport or dyn.model.v_max < math.inf:
            raise ValueError("the fused step is for single integrators without a speed limit")
        self.dyn = dyn
        self.n = dyn.n
        self.ref1, self.ref2 = ref
        self.atol, self.rtol = atol, rtol
        self.neighbours = None   # callable t -> (d, S1, S2)
        self.target = None       # callable t -> (p_hat, v_hat or None), for f = the target
        self._f_cache = (None, None)
        self._g_cache = (None, None)

    # Curve positions are reused: a step starts where the previous one ended.
    def _f_pos(self, w1):
        cw, cp = self._f_cache
        if cw == w1:
            return cp
        p = self.dyn.f.jet(w1, _SCALAR)[0]
        self._f_cache = (w1, p)
        return p

    def _g_pos(self, w2):
        cw, cp = self._g_cache
        if cw == w2:
            return cp
        p = self.dyn.g.jet(w2, _SCALAR)[0]
        self._g_cache = (w2, p)
        return p

    def __call__(self, t: float, y: tuple, h: float):
        dyn, n = self.dyn, self.n
        s1, s2 = dyn.w1_speed, dyn.w2_speed
        k = dyn.k
        kc1, kc2 = dyn.kc1, dyn.kc2
        half = 0.5 * h
        tm = t + half
        tracking = dyn.f is None
        if tracking:
            p_hat, v_hat = self.target(tm)
            v = v_hat if dyn.target_feed_forward else None
        d, S1, S2 = self.neighbours(tm)

        # transport(h/2): w += w*' h/2, x += f(w1') - f(w1) + g(w2') - g(w2) (+ v h/2)
        x = list(y[:n])
        w1, w2 = y[n + 1], y[n + 2]
        w1a, w2a = w1 + s1 * half, w2 + s2 * half
        g0 = self._g_pos(w2)
        ga, dga, _ = dyn.g.jet(w2a, _SCALAR)
        self._g_cache = (w2a, ga)
        if tracking:
            fa = p_hat
            dfa = (0.0, 0.0, 0.0)
            for j in range(n):
                x[j] += ga[j] - g0[j] + (v[j] * half if v is not None else 0.0)
        else:
            f0 = self._f_pos(w1)
            fa, dfa, _ = dyn.f.jet(w1a, _SCALAR)
            self._f_cache = (w1a, fa)
            for j in range(n):
                x[j] += fa[j] - f0[j] + ga[j] - g0[j]

        # relaxation at the midpoint state: F = (-K phi, sum k phi f' + c1, sum k phi g' + c2)
        a = GAMMA * h
        phi = [x[j] - fa[j] - ga[j] for j in range(n)]
        kphi = [k[j] * phi[j] for j in range(n)]
        r1 = r2 = 0.0
        s11 = 1.0 + a * kc1 * d
        s22 = 1.0 + a * kc2 * d
        s12 = 0.0
        kt = [k[j] / (1.0 + a * k[j]) for j in range(n)]
        for j in range(n):
            r1 += kphi[j] * dfa[j]
            r2 += kphi[j] * dga[j]
            s11 += a * kt[j] * dfa[j] * dfa[j]
            s22 += a * kt[j] * dga[j] * dga[j]
            s12 += a * kt[j] * dfa[j] * dga[j]
        r1 += -kc1 * (d * (w1a - self.ref1) - S1)
        r2 += -kc2 * (d * (w2a - self.ref2) - S2)
        det = s11 * s22 - s12 * s12

        def solve(rx, rw1, rw2):
            b1, b2 = rw1, rw2
            for j in range(n):
                b1 += a * kt[j] * dfa[j] * rx[j]
                b2 += a * kt[j] * dga[j] * rx[j]
            d1 = (s22 * b1 - s12 * b2) / det
            d2 = (s11 * b2 - s12 * b1) / det
            dx = [(rx[j] + a * k[j] * (dfa[j] * d1 + dga[j] * d2)) / (1.0 + a * k[j]) for j in range(n)]
            return dx, d1, d2

        k1x, k1w1, k1w2 = solve([-q for q in kphi], r1, r2)
        # stage 2 at y + h k1
        x1 = [x[j] + h * k1x[j] for j in range(n)]
        w11, w21 = w1a + h * k1w1, w2a + h * k1w2
        g1, dg1, _ = dyn.g.jet(w21, _SCALAR)
        if tracking:
            f1, df1 = p_hat, (0.0, 0.0, 0.0)
        else:
            f1, df1, _ = dyn.f.jet(w11, _SCALAR)
        q1 = q2 = 0.0
        rx2 = []
        for j in range(n):
            kp = k[j] * (x1[j] - f1[j] - g1[j])
            q1 += kp * df1[j]
            q2 += kp * dg1[j]
            rx2.append(-kp - 2.0 * k1x[j])
        q1 += -kc1 * (d * (w11 - self.ref1) - S1) - 2.0 * k1w1
        q2 += -kc2 * (d * (w21 - self.ref2) - S2) - 2.0 * k1w2
        k2x, k2w1, k2w2 = solve(rx2, q1, q2)

        xb = [x[j] + 1.5 * h * k1x[j] + 0.5 * h * k2x[j] for j in range(n)]
        w1b = w1a + 1.5 * h * k1w1 + 0.5 * h * k2w1
        w2b = w2a + 1.5 * h * k1w2 + 0.5 * h * k2w2
        est = ([half * (k1x[j] + k2x[j]) for j in range(n)], half * (k1w1 + k2w1), half * (k1w2 + k2w2))

        # error norm (Dynamics.step_error) at the midpoint state
        e1, e2 = est[1], est[2]
        err2 = e1 * e1 + e2 * e2
        for j in range(n):
            e_phi = est[0][j] - dfa[j] * e1 - dga[j] * e2
            err2 = max(err2, e_phi * e_phi)
        err = math.sqrt(err2) / (self.atol + self.rtol * math.sqrt(sum(p * p for p in phi)))

        # transport(h/2) from the relaxed state
        w1c, w2c = w1b + s1 * half, w2b + s2 * half
        gb = dyn.g.jet(w2b, _SCALAR)[0]
        gc = dyn.g.jet(w2c, _SCALAR)[0]
        self._g_cache = (w2c, gc)
        if tracking:
            for j in range(n):
                xb[j] += gc[j] - gb[j] + (v[j] * half if v is not None else 0.0)
        else:
            fb = dyn.f.jet(w1b, _SCALAR)[0]
            fc = dyn.f.jet(w1c, _SCALAR)[0]
            self._f_cache = (w1c, fc)
            for j in range(n):
                xb[j] += fc[j] - fb[j] + gc[j] - gb[j]
        theta = y[n]
        y_mid = (*x, theta, w1a, w2a)
        est_full = (*est[0], 0.0, est[1], est[2])
        return (*xb, theta, w1c, w2c), est_full, y_mid, err

