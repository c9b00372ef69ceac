"""A fused split step for one single integrator on Python floats: the robot process's fast path.

The same arithmetic as dgvf.core.models.Dynamics (transport, relaxation_rates, solver, step_error)
composed by dgvf.core.integrate.split_step, written out without tuples, generators or closures
over the state, and reusing curve evaluations between the transport and the relaxation.
bench/agents.py showed the need (the generic step took ~0.1 ms of a ~0.4 ms tick budget);
tests/test_scalar_step.py proves the two agree to rounding on random states, for m = 2, 3, 4.
m = 2 is written out with named scalars (the paper's two behaviours) and one loop over the axes
per stage: with loops over the behaviours a step on paper-formation's cheap curves took 46 us
instead of 21 us, and a list comprehension per quantity cost a quarter of an agent's tick
(docs/performance.md, "A leaner tick"). ``rates`` gives the full derivative at a state without
building a Field, for telemetry.

The neighbours enter through c_k(w) = -kc_k (d (w_k - w*_k,i) - S_k), with d the number of
neighbours in the sum and S_k = sum_j (w_k,j(t) - w*_k,j) their predicted values at the step's
midpoint time (where split_step evaluates the relaxation). A pinned target adds
-kc_L (w1 - w1*_i - w1_L(t)) to c_1.
"""

from __future__ import annotations

import math

from dgvf.core.backend import SCALAR as _SCALAR
from dgvf.core.field import Field, coordination_sum
from dgvf.core.integrate import GAMMA
from dgvf.core.models import Dynamics
from dgvf.core.spd import spd_solver

_ZERO3 = (0.0, 0.0, 0.0)  # the target's curve derivative: its position is given


class ScalarSplitStep:
    """``step(t, y, h) -> (y+, est, y_mid, err)`` for Stepper, with ``err`` already scaled.

    ``ref`` holds the robot's m reference offsets w*_k,i. Set before stepping:

    - ``neighbours``: callable t -> (d, S) with S the m sums S_k (a tuple); the two-behaviour
      form (d, S1, S2) is accepted as well;
    - ``target``: callable t -> (p_hat, v_hat or None), when f_1 is the target;
    - ``leader``: callable t -> w1_L(t), when the robot hears a pinned target, with
      ``leader_gain`` kc_L (dgvf.core.scenario.model.Leader).
    """

    def __init__(self, dyn: Dynamics, ref: tuple, atol: float, rtol: float,
                 leader_gain: float = 0.0):
        if not dyn.model.exact_transport or dyn.model.v_max < math.inf:
            raise ValueError("the fused step is for single integrators without a speed limit")
        if len(ref) != dyn.m:
            raise ValueError(f"{len(ref)} reference offsets for {dyn.m} virtual coordinates")
        self.dyn = dyn
        self.n = dyn.n
        self.m = dyn.m
        self.ref = tuple(ref)
        self.atol, self.rtol = atol, rtol
        self.neighbours = None   # callable t -> (d, S)
        self.target = None       # callable t -> (p_hat, v_hat or None), for f_1 = the target
        self.leader = None       # callable t -> w1_L(t), for a robot that hears a pinned target
        self.leader_gain = leader_gain
        self._cache = [(None, None)] * dyn.m  # (w_k, f_k(w_k)): a step starts where one ended
        self._step = self._step2 if dyn.m == 2 else self._step_m

    # The two-behaviour names.
    @property
    def ref1(self) -> float:
        return self.ref[0]

    @property
    def ref2(self) -> float:
        return self.ref[1]

    def _pos(self, q, w):
        cw, cp = self._cache[q]
        if cw == w:
            return cp
        p = self.dyn.curves[q].jet(w, _SCALAR)[0]
        self._cache[q] = (w, p)
        return p

    def __call__(self, t: float, y: tuple, h: float):
        return self._step(t, y, h)

    def _sums(self, t):
        """(d, S) from the neighbours callable, accepting the (d, S1, S2) form."""
        d, *S = self.neighbours(t)
        return d, (S[0] if len(S) == 1 else S)

    def rates(self, t: float, y: tuple) -> tuple:
        """The full state derivative (x', theta' = 0, w_1', ..., w_m') at (t, y): Dynamics.rates
        with the coordination from the neighbours' sums (dgvf.core.field.coordination_sum), for
        the robot's telemetry and an external robot's command (tests/test_scalar_step.py)."""
        target = self.target(t) if self.dyn.curves[0] is None else None
        d, S = self._sums(t)
        w_leader = self.leader(t) if self.leader is not None else None
        fld, dw, _ = scalar_field(self.dyn, self.ref, self.leader_gain, y, target, d, S, w_leader)
        return (*fld.chi_x, 0.0, *dw)

    def _step2(self, t: float, y: tuple, h: float):
        """m = 2 with named scalars: the same arithmetic as _step_m, in the same order (the
        golden tests compare bits), with one loop over the n axes per stage instead of a
        comprehension per quantity (a robot process runs this every tick)."""
        dyn, n = self.dyn, self.n
        s1, s2 = dyn.speeds
        k = dyn.k
        kc1, kc2 = dyn.kc
        f, g = dyn.curves
        ref1, ref2 = self.ref
        half = 0.5 * h
        tm = t + half
        tracking = f is None
        v = None
        if tracking:
            p_hat, v_hat = self.target(tm)
            v = v_hat if dyn.target_feed_forward else None
        d, (S1, S2) = self._sums(tm)
        w_leader = self.leader(tm) if self.leader is not None else None
        kcL = self.leader_gain
        r = range(n)

        # transport(h/2): w += w*' h/2, x += f(w1') - f(w1) + g(w2') - g(w2) (+ v h/2)
        w1, w2 = y[n + 1], y[n + 2]
        w1a, w2a = w1 + s1 * half, w2 + s2 * half
        g0 = self._pos(1, w2)
        ga, dga, _ = g.jet(w2a, _SCALAR)
        self._cache[1] = (w2a, ga)
        x = list(y[:n])
        if tracking:
            fa, dfa = p_hat, _ZERO3
            for j in r:
                x[j] += ga[j] - g0[j] + (v[j] * half if v is not None else 0.0)
        else:
            f0 = self._pos(0, w1)
            fa, dfa, _ = f.jet(w1a, _SCALAR)
            self._cache[0] = (w1a, fa)
            for j in r:
                x[j] += fa[j] - f0[j] + ga[j] - g0[j]

        # relaxation at the midpoint state: F = (-K phi, sum k phi f' + c1, sum k phi g' + c2),
        # and W's closed-form solve (I - a W)^-1: per axis a k_j, 1 + a k_j and a kt_j f'_j, g'_j
        # with kt_j = k_j / (1 + a k_j), and the 2 x 2 system s for the w corrections
        a = GAMMA * h
        kphi, ak, den, af, ag = [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n
        phi2 = r1 = r2 = s12 = 0.0
        s11 = 1.0 + a * kc1 * d
        s22 = 1.0 + a * kc2 * d
        if w_leader is not None:
            s11 += a * kcL
        for j in r:
            p = x[j] - fa[j] - ga[j]
            phi2 += p * p
            kp = kphi[j] = k[j] * p
            akj = ak[j] = a * k[j]
            dj = den[j] = 1.0 + akj
            akt = a * (k[j] / dj)
            afj = af[j] = akt * dfa[j]
            agj = ag[j] = akt * dga[j]
            r1 += kp * dfa[j]
            r2 += kp * dga[j]
            s11 += afj * dfa[j]
            s22 += agj * dga[j]
            s12 += afj * dga[j]
        r1 += -kc1 * (d * (w1a - ref1) - S1)
        r2 += -kc2 * (d * (w2a - ref2) - S2)
        if w_leader is not None:
            r1 += -kcL * ((w1a - ref1) - w_leader)
        det = s11 * s22 - s12 * s12

        # stage 1: k1 = (I - a W)^-1 F, with F_x = -K phi
        b1, b2 = r1, r2
        for j in r:
            b1 += af[j] * -kphi[j]
            b2 += ag[j] * -kphi[j]
        k1w1 = (s22 * b1 - s12 * b2) / det
        k1w2 = (s11 * b2 - s12 * b1) / det
        k1x, x1 = [0.0] * n, [0.0] * n
        for j in r:
            kx = k1x[j] = (-kphi[j] + ak[j] * (dfa[j] * k1w1 + dga[j] * k1w2)) / den[j]
            x1[j] = x[j] + h * kx

        # stage 2 at y + h k1: k2 = (I - a W)^-1 (F(y + h k1) - 2 k1)
        w11, w21 = w1a + h * k1w1, w2a + h * k1w2
        g1, dg1, _ = g.jet(w21, _SCALAR)
        if tracking:
            f1, df1 = p_hat, _ZERO3
        else:
            f1, df1, _ = f.jet(w11, _SCALAR)
        q1 = q2 = 0.0
        rx2 = [0.0] * n
        for j in r:
            kp = k[j] * (x1[j] - f1[j] - g1[j])
            q1 += kp * df1[j]
            q2 += kp * dg1[j]
            rx2[j] = -kp - 2.0 * k1x[j]
        c1 = -kc1 * (d * (w11 - ref1) - S1)
        if w_leader is not None:
            c1 = c1 - kcL * ((w11 - ref1) - w_leader)
        q1 += c1 - 2.0 * k1w1
        q2 += -kc2 * (d * (w21 - ref2) - S2) - 2.0 * k1w2
        b1, b2 = q1, q2
        for j in r:
            b1 += af[j] * rx2[j]
            b2 += ag[j] * rx2[j]
        k2w1 = (s22 * b1 - s12 * b2) / det
        k2w2 = (s11 * b2 - s12 * b1) / det

        # y+ = y + 3/2 h k1 + 1/2 h k2, the estimate h/2 (k1 + k2) and its norm
        # (Dynamics.step_error) at the midpoint state
        h15 = 1.5 * h
        w1b = w1a + h15 * k1w1 + half * k2w1
        w2b = w2a + h15 * k1w2 + half * k2w2
        e1, e2 = half * (k1w1 + k2w1), half * (k1w2 + k2w2)
        err2 = e1 * e1 + e2 * e2
        xb, est_x = [0.0] * n, [0.0] * n
        for j in r:
            k2x = (rx2[j] + ak[j] * (dfa[j] * k2w1 + dga[j] * k2w2)) / den[j]
            xb[j] = x[j] + h15 * k1x[j] + half * k2x
            ex = est_x[j] = half * (k1x[j] + k2x)
            e_phi = ex - dfa[j] * e1 - dga[j] * e2
            if e_phi * e_phi > err2:
                err2 = e_phi * e_phi
        err = math.sqrt(err2) / (self.atol + self.rtol * math.sqrt(phi2))

        # transport(h/2) from the relaxed state
        w1c, w2c = w1b + s1 * half, w2b + s2 * half
        gb = g.jet(w2b, _SCALAR)[0]
        gc = g.jet(w2c, _SCALAR)[0]
        self._cache[1] = (w2c, gc)
        if tracking:
            for j in r:
                xb[j] += gc[j] - gb[j] + (v[j] * half if v is not None else 0.0)
        else:
            fb = f.jet(w1b, _SCALAR)[0]
            fc = f.jet(w1c, _SCALAR)[0]
            self._cache[0] = (w1c, fc)
            for j in r:
                xb[j] += fc[j] - fb[j] + gc[j] - gb[j]
        theta = y[n]
        return (*xb, theta, w1c, w2c), (*est_x, 0.0, e1, e2), (*x, theta, w1a, w2a), err

    def _step_m(self, t: float, y: tuple, h: float):
        """Any m: loops over the behaviours and the m x m solve of dgvf.core.spd."""
        dyn, n, m = self.dyn, self.n, self.m
        curves, speeds, k, kc, ref = dyn.curves, dyn.speeds, dyn.k, dyn.kc, self.ref
        half = 0.5 * h
        tm = t + half
        tracking = curves[0] is None
        v = None
        if tracking:
            p_hat, v_hat = self.target(tm)
            v = v_hat if dyn.target_feed_forward else None
        d, S = self._sums(tm)
        w_leader = self.leader(tm) if self.leader is not None else None
        kc_leader = self.leader_gain

        # transport(h/2): w += w*' h/2, x += sum_k f_k(w_k') - f_k(w_k) (+ v h/2)
        x = list(y[:n])
        w = y[n + 1:n + 1 + m]
        wa = [w[q] + speeds[q] * half for q in range(m)]
        pa, dpa = [None] * m, [None] * m
        shift = None
        for q in range(m):
            if curves[q] is None:
                pa[q], dpa[q] = p_hat, (0.0, 0.0, 0.0)
                continue
            p0 = self._pos(q, w[q])
            pa[q], dpa[q], _ = curves[q].jet(wa[q], _SCALAR)
            self._cache[q] = (wa[q], pa[q])
            if shift is None:
                shift = [pa[q][j] - p0[j] for j in range(n)]
            else:
                shift = [shift[j] + pa[q][j] - p0[j] for j in range(n)]
        _add_shift(x, shift, v, half, tracking)

        # relaxation at the midpoint state: F = (-K phi, sum_j k_j phi_j f_k,j' + c_k)
        a = GAMMA * h
        phi = []
        for j in range(n):
            p = x[j]
            for q in range(m):
                p = p - pa[q][j]
            phi.append(p)
        kphi = [k[j] * phi[j] for j in range(n)]
        kt = [k[j] / (1.0 + a * k[j]) for j in range(n)]
        r = [0.0] * m
        Smat = [[0.0] * m for _ in range(m)]
        for p in range(m):
            Smat[p][p] = 1.0 + a * kc[p] * d
        if w_leader is not None:
            Smat[0][0] += a * kc_leader
        for j in range(n):
            akt = a * kt[j]
            for p in range(m):
                up = dpa[p][j]
                r[p] += kphi[j] * up
                Smat[p][p] += akt * up * up
                for q in range(p):
                    Smat[p][q] += akt * dpa[q][j] * up
        for p in range(m):
            r[p] += -kc[p] * (d * (wa[p] - ref[p]) - S[p])
        if w_leader is not None:
            r[0] += -kc_leader * ((wa[0] - ref[0]) - w_leader)
        solve_w = spd_solver(Smat)

        def solve(rx, rw):
            b = list(rw)
            for j in range(n):
                akt = a * kt[j]
                for p in range(m):
                    b[p] += akt * dpa[p][j] * rx[j]
            dw = solve_w(b)
            dx = []
            for j in range(n):
                back = dpa[0][j] * dw[0]
                for p in range(1, m):
                    back = back + dpa[p][j] * dw[p]
                dx.append((rx[j] + a * k[j] * back) / (1.0 + a * k[j]))
            return dx, dw

        k1x, k1w = solve([-q for q in kphi], r)
        # stage 2 at y + h k1
        x1 = [x[j] + h * k1x[j] for j in range(n)]
        w1 = [wa[p] + h * k1w[p] for p in range(m)]
        p1, dp1 = [None] * m, [None] * m
        for q in range(m):
            if curves[q] is None:
                p1[q], dp1[q] = p_hat, (0.0, 0.0, 0.0)
            else:
                p1[q], dp1[q], _ = curves[q].jet(w1[q], _SCALAR)
        rq = [0.0] * m
        rx2 = []
        for j in range(n):
            e = x1[j]
            for q in range(m):
                e = e - p1[q][j]
            kp = k[j] * e
            for q in range(m):
                rq[q] += kp * dp1[q][j]
            rx2.append(-kp - 2.0 * k1x[j])
        for p in range(m):
            c = -kc[p] * (d * (w1[p] - ref[p]) - S[p])
            if p == 0 and w_leader is not None:
                c = c - kc_leader * ((w1[0] - ref[0]) - w_leader)
            rq[p] += c - 2.0 * k1w[p]
        k2x, k2w = solve(rx2, rq)

        xb = [x[j] + 1.5 * h * k1x[j] + 0.5 * h * k2x[j] for j in range(n)]
        wb = [wa[p] + 1.5 * h * k1w[p] + 0.5 * h * k2w[p] for p in range(m)]
        est_x = [half * (k1x[j] + k2x[j]) for j in range(n)]
        est_w = [half * (k1w[p] + k2w[p]) for p in range(m)]

        # error norm (Dynamics.step_error) at the midpoint state
        err2 = est_w[0] * est_w[0]
        for p in range(1, m):
            err2 = err2 + est_w[p] * est_w[p]
        for j in range(n):
            e_phi = est_x[j]
            for p in range(m):
                e_phi = e_phi - dpa[p][j] * est_w[p]
            err2 = max(err2, e_phi * e_phi)
        err = math.sqrt(err2) / (self.atol + self.rtol * math.sqrt(sum(p * p for p in phi)))

        # transport(h/2) from the relaxed state
        wc = [wb[p] + speeds[p] * half for p in range(m)]
        shift = None
        for q in range(m):
            if curves[q] is None:
                continue
            pb = curves[q].jet(wb[q], _SCALAR)[0]
            pc = curves[q].jet(wc[q], _SCALAR)[0]
            self._cache[q] = (wc[q], pc)
            if shift is None:
                shift = [pc[j] - pb[j] for j in range(n)]
            else:
                shift = [shift[j] + pc[j] - pb[j] for j in range(n)]
        _add_shift(xb, shift, v, half, tracking)
        theta = y[n]
        y_mid = (*x, theta, *wa)
        return (*xb, theta, *wc), (*est_x, 0.0, *est_w), y_mid, err


def _add_shift(x: list, shift: list, v, half: float, tracking: bool) -> None:
    """x += shift (+ v h/2 for a tracked target with velocity feed-forward), in place."""
    if tracking:
        for j, s in enumerate(shift):
            x[j] += s + (v[j] * half if v is not None else 0.0)
    else:
        for j, s in enumerate(shift):
            x[j] += s


def scalar_field(dyn: Dynamics, ref: tuple, leader_gain: float, y: tuple, target, d: int, S: tuple,
                 w_leader: float | None) -> tuple[Field, list, tuple | None]:
    """One robot's field at y on floats, and its w rates with the coordination from d neighbours
    and their sums S (dgvf.core.field.coordination_sum): (Field, [w_1', ..., w_m'], v_ff).

    guiding_field's arithmetic in its order, written out without a tuple per intermediate: the
    robot processes' fused forms (``ScalarSplitStep.rates``, dgvf.core.scalar_unicycle) share it.
    ``target`` is (p_hat, v_hat or None) when f_1 is the target, ``w_leader`` the pinned target's
    parameter w1_L(t) when the robot hears it (gain ``leader_gain``).
    """
    n, m = dyn.n, dyn.m
    curves, speeds, k, kc = dyn.curves, dyn.speeds, dyn.k, dyn.kc
    v_ff = None
    pos, der, der2 = [], [], []
    for q in range(m):
        if curves[q] is None:  # f_1 is the target's estimate
            p_hat, v_hat = target
            v_ff = v_hat if dyn.target_feed_forward else None
            pos.append(p_hat)
            der.append(_ZERO3)
            der2.append(_ZERO3)
        else:
            p, dp, ddp = curves[q].jet(y[n + 1 + q], _SCALAR)
            pos.append(p)
            der.append(dp)
            der2.append(ddp)
    # phi = ((x - f_1) - f_2) - ..., chi_x = (s_1 f_1' + s_2 f_2' + ...) - K phi
    phi, kphi, chi_x = [], [], []
    for j in range(n):
        p = y[j] - pos[0][j] - pos[1][j]
        v = speeds[0] * der[0][j] + speeds[1] * der[1][j]
        for q in range(2, m):
            p = p - pos[q][j]
            v = v + speeds[q] * der[q][j]
        kp = k[j] * p
        phi.append(p)
        kphi.append(kp)
        chi_x.append(v - kp if v_ff is None else v - kp + v_ff[j])
    # w_k' = chi_wk + c_k, chi_wk = w_k*' + sum_j k_j phi_j f_k,j'
    chi_w, dw = [], []
    for q in range(m):
        dq = der[q]
        total = 0.0
        for j in range(n):
            total = total + kphi[j] * dq[j]
        chi = speeds[q] + total
        chi_w.append(chi)
        dw.append(chi + coordination_sum(y[n + 1 + q], ref[q], d, S[q], kc[q],
                                         w_leader if q == 0 else None, leader_gain))
    fld = Field(tuple(phi), tuple(chi_x), tuple(chi_w), tuple(dq[:n] for dq in der),
                tuple(dq[:n] for dq in der2))
    return fld, dw, v_ff
