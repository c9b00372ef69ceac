"""Robot models and the closed loop of the field with a model, for m behaviours.

State layout, for one robot (floats) or a group (arrays), in one tuple:
    (x_1, ..., x_n, theta, w_1, ..., w_m)
theta is the heading of a unicycle; a single integrator carries it unchanged. m = 2 is the paper's
(w1, w2); the two-behaviour names (f, g, kc1, kc2, w1_speed, w2_speed) remain as properties.

Models:
- SingleIntegrator: x' = sat(chi_x, v_max).
- Unicycle (paper section IV): v = min(|chi_xy|, v_max), theta_d = atan2(chi_y, chi_x),
  omega = k_theta wrap(theta_d - theta) (the paper's proportional law) or, with
  ``heading_law = "feed_forward"``, plus theta_d' (no steady lag on curving orbits);
  z' = v chi_z / |chi_xy| (the paper's u_z) when n = 3. omega and z' are saturated.
Both: w_k' = chi_wk + c_k (c: the coordination terms, computed by the caller).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

from dgvf.core.backend import dot, wrap_angle
from dgvf.core.curves import Curve
from dgvf.core.field import Field, guiding_field
from dgvf.core.spd import spd_solver

_TINY = 1e-12


@dataclass(frozen=True)
class SingleIntegrator:
    v_max: float = math.inf  # m/s, saturation of |x'|

    # x' = chi_x: on the path the feed-forward's flow is known exactly (Dynamics.transport), and
    # the rest is the stiff relaxation solved implicitly (dgvf.core.integrate.split_step)
    exact_transport = True

    def motion(self, x, theta, fld: Field, dw, v_ff, k, speeds, xp):
        """(x', theta') for the field ``fld``; ``dw`` the m rates w_k' (unused here)."""
        chi = fld.chi_x
        if self.v_max < math.inf:
            speed = xp.sqrt(dot(chi, chi))
            ratio = xp.minimum(1.0, self.v_max / xp.maximum(speed, _TINY))
            chi = tuple(c * ratio for c in chi)
        return chi, 0.0 * theta


@dataclass(frozen=True)
class Unicycle:
    k_theta: float = 5.0                      # 1/s, heading gain
    heading_law: Literal["proportional", "feed_forward"] = "feed_forward"
    v_max: float = math.inf                   # m/s
    omega_max: float = math.inf               # rad/s
    climb_max: float = math.inf               # m/s, |z'| in 3D

    exact_transport = False  # x' follows the heading, not chi_x: integrated explicitly (dopri_step)

    def motion(self, x, theta, fld: Field, dw, v_ff, k, speeds, xp):
        """(x', theta'): speed |chi_xy|, heading towards chi_xy, and theta_d' with feed-forward.

        ``dw`` holds the m rates w_k' (the field's derivative along the motion needs them),
        ``speeds`` the m desired speeds w_k*'.
        """
        n = len(x)
        cx, cy = fld.chi_x[0], fld.chi_x[1]
        speed = xp.sqrt(cx * cx + cy * cy)
        safe = xp.maximum(speed, _TINY)
        v = xp.minimum(speed, self.v_max) if self.v_max < math.inf else speed
        dx = [v * xp.cos(theta), v * xp.sin(theta)]
        if n == 3:
            dz = v * fld.chi_x[2] / safe
            dx.append(xp.clip(dz, -self.climb_max, self.climb_max)
                      if self.climb_max < math.inf else dz)
        omega = self.k_theta * wrap_angle(xp.atan2(cy, cx) - theta, xp)
        if self.heading_law == "feed_forward":
            # theta_d' = (chi_x chi_y' - chi_y chi_x') / |chi_xy|^2, with chi' the time derivative
            # of chi_x along the motion:
            #   chi' = sum_k w_k*' f_k'' w_k' - K (x' - sum_k f_k' w_k' - v_T),
            # summed as ((x' - f_1' w_1') - f_2' w_2') - ... in x and y (zip stops at two).
            d, dd = fld.d, fld.dd
            dw1, dw2 = dw[0], dw[1]
            s1, s2 = speeds[0], speeds[1]
            phi_rate = [p - a * dw1 - b * dw2 for p, a, b in zip(dx, d[0], d[1], strict=False)]
            turn = [s1 * a * dw1 + s2 * b * dw2 for a, b in zip(dd[0][:2], dd[1], strict=False)]
            for sk, dk, ddk, dwk in zip(speeds[2:], d[2:], dd[2:], dw[2:], strict=True):
                phi_rate = [p - a * dwk for p, a in zip(phi_rate, dk, strict=False)]
                turn = [tj + sk * a * dwk for tj, a in zip(turn, ddk, strict=False)]
            if v_ff is not None:
                phi_rate = [p - v for p, v in zip(phi_rate, v_ff, strict=False)]
            rate = [tj - kj * p for tj, kj, p in zip(turn, k, phi_rate, strict=False)]
            omega = omega + (cx * rate[1] - cy * rate[0]) / (safe * safe)
        if self.omega_max < math.inf:
            omega = xp.clip(omega, -self.omega_max, self.omega_max)
        return tuple(dx), omega


Model = SingleIntegrator | Unicycle


@dataclass(frozen=True)
class Dynamics:
    """The closed loop for robots that share their curves, gains and model: one robot or a group.

    ``curves`` holds f_1..f_m (m >= 2); ``curves[0] = None`` means the interception part is the
    target's estimated position, supplied per call as ``target = (p_hat, v_hat)``; with
    ``target_feed_forward`` v_hat is added to chi_x. ``kc`` and ``speeds`` hold the m consensus
    gains kc_k and desired parametric speeds w_k*' (1/s). Coordination terms ``c`` are passed in
    as a tuple of m components (the caller knows the neighbours).
    """

    n: int
    model: Model
    curves: tuple            # (f_1, ..., f_m): Curve, f_1 may be None (the target)
    k: tuple                 # path gains k_1..k_n (1/s)
    kc: tuple                # coordination gains kc_1..kc_m
    speeds: tuple            # desired parametric speeds w_1*'..w_m*' (1/s)
    target_feed_forward: bool = False

    def __post_init__(self):
        m = len(self.curves)
        if m < 2 or len(self.kc) != m or len(self.speeds) != m:
            raise ValueError(f"Dynamics needs m >= 2 curves with one gain and one speed each "
                             f"(got {m} curves, {len(self.kc)} gains, {len(self.speeds)} speeds)")
        if any(c is None for c in self.curves[1:]):
            raise ValueError("only f_1 (the interception part) may be the target (None)")

    # --- the two-behaviour names ------------------------------------------------------------------

    @cached_property
    def m(self) -> int:
        return len(self.curves)

    @property
    def f(self) -> Curve | None:
        return self.curves[0]

    @property
    def g(self) -> Curve:
        return self.curves[1]

    @property
    def kc1(self) -> float:
        return self.kc[0]

    @property
    def kc2(self) -> float:
        return self.kc[1]

    @property
    def w1_speed(self) -> float:
        return self.speeds[0]

    @property
    def w2_speed(self) -> float:
        return self.speeds[1]

    def _two_behaviour_args(self, c, target, xp, legacy):
        """The two-behaviour call form (state, c1, c2, target, xp) as (c, target, xp)."""
        if self.m != 2 or len(legacy) != 1:
            raise TypeError("pass the coordination terms as one tuple of m components: "
                            "rates(state, c, target, xp)")
        return (c, target), xp, legacy[0]

    # --- the field and the state derivative -------------------------------------------------------

    def field(self, state: tuple, target, xp) -> Field:
        n = self.n
        curves = self.curves
        w = state[n + 1:n + 1 + self.m]
        if curves[0] is None:
            p_hat, v_hat = target
            jets = [(tuple(p_hat) + (0.0,) * (3 - n), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))]
            v_ff = v_hat if self.target_feed_forward else None
        else:
            jets = [curves[0].jet(w[0], xp)]
            v_ff = None
        for q in range(1, len(curves)):
            jets.append(curves[q].jet(w[q], xp))
        return guiding_field(state[:n], jets, self.k, self.speeds, v_ff)

    def rates(self, state: tuple, c, target, xp, *legacy) -> tuple[tuple, Field]:
        """The full state derivative (x', theta', w_1'..w_m') and the field.

        ``c`` holds the m coordination terms (dgvf.core.field.coordination); the two-behaviour
        form rates(state, c1, c2, target, xp) is accepted for m = 2.
        """
        if legacy:
            c, target, xp = self._two_behaviour_args(c, target, xp, legacy)
        n = self.n
        fld = self.field(state, target, xp)
        dw = tuple(chi + ck for chi, ck in zip(fld.chi_w, c, strict=True))
        dx, dtheta = self.model.motion(state[:n], state[n], fld, dw, self._v_ff(target),
                                       self.k, self.speeds, xp)
        return (*dx, dtheta, *dw), fld

    def _v_ff(self, target):
        return target[1] if (self.curves[0] is None and self.target_feed_forward) else None

    # --- integration: exact transport + implicit relaxation (see dgvf.core.integrate) ------------

    def transport(self, state: tuple, dt: float, target, xp) -> tuple:
        """Exact flow of the feed-forward part over dt (single integrators; others unchanged).

        On the path the field is the feed-forward x' = sum_k w_k*' f_k' + v_ff, w' = w*', whose
        flow is known: w_k += w_k*' dt and x += sum_k (f_k(w_k + w_k*' dt) - f_k(w_k)) + v_ff dt.
        Moving robots along it exactly keeps phi unchanged at any step size.
        """
        if not self.model.exact_transport:
            return state
        n = self.n
        w = state[n + 1:n + 1 + self.m]
        w_new = tuple(wk + sk * dt for wk, sk in zip(w, self.speeds, strict=True))
        shift = None
        for curve, a, b in zip(self.curves, w, w_new, strict=True):
            if curve is None:  # the target: its motion enters as v_ff below
                continue
            pa, pb = curve.jet(a, xp)[0][:n], curve.jet(b, xp)[0][:n]
            if shift is None:
                shift = [qb - qa for qa, qb in zip(pa, pb, strict=True)]
            else:
                shift = [s + qb - qa for s, qa, qb in zip(shift, pa, pb, strict=True)]
        if self.f is None:
            v = self._v_ff(target)
            shift = [s + (v[j] * dt if v is not None else 0.0) for j, s in enumerate(shift)]
        return (*(xj + d for xj, d in zip(state[:n], shift, strict=True)), state[n], *w_new)

    def relaxation_rates(self, state: tuple, c, target, xp, *legacy) -> tuple[tuple, Field]:
        """The state derivative minus the transport: -K phi (with saturation) and the w terms.

        Zero on the path with coordination met, so the implicit step has nothing to get wrong
        there. ``c`` as in :meth:`rates`.
        """
        if legacy:
            c, target, xp = self._two_behaviour_args(c, target, xp, legacy)
        F, fld = self.rates(state, c, target, xp)
        if not self.model.exact_transport:
            return F, fld
        n = self.n
        v = self._v_ff(target)
        speeds = self.speeds
        rx = []
        for j in range(n):
            tx = speeds[0] * fld.d[0][j]
            for sk, dk in zip(speeds[1:], fld.d[1:], strict=True):
                tx = tx + sk * dk[j]
            rx.append(F[j] - (tx + (v[j] if v is not None else 0.0)))
        rw = (F[n + 1 + q] - sk for q, sk in enumerate(speeds))
        return (*rx, F[n], *rw), fld

    def solver(self, fld: Field, degree, a: float, xp, leader_gain=None):
        """r -> (I - a W)^{-1} r for the relaxation of single integrators (dgvf.core.integrate).

        W = -grad(Phi)^T K grad(Phi) - diag(0, kc_1 d (+ kc_L), kc_2 d, ..., kc_m d),
        grad(Phi) = [I, -f_1', ..., -f_m'], d the robot's number of neighbours in the sum and
        ``leader_gain`` kc_L where the robot hears a pinned target (neighbours and the leader
        enter explicitly through F): the relaxation's Jacobian except the sum_j k_j phi_j f_k,j''
        terms, which vanish on the path and, far from it, make W indefinite. Eliminating x leaves
        the m x m Schur complement on the w's

            S_kl = delta_kl (1 + a kc_k d) + a sum_j kt_j f_k,j' f_l,j',   kt = K (I + a K)^-1,

        symmetric positive definite, solved elementwise over robots (dgvf.core.spd) and never
        singular.
        """
        if not self.model.exact_transport:
            raise ValueError("the implicit relaxation step is for single integrators")
        n, m = self.n, self.m
        k = self.k
        U = fld.d
        kt = tuple(kj / (1.0 + a * kj) for kj in k)  # eliminating x: K (I + aK)^{-1}
        S = [[None] * m for _ in range(m)]
        for p in range(m):
            diag = self.kc[p] * degree
            if p == 0 and leader_gain is not None:
                diag = diag + leader_gain
            S[p][p] = 1.0 + a * (diag + dot(kt, tuple(u * u for u in U[p])))
            for q in range(p):
                S[p][q] = a * dot(kt, tuple(u * v for u, v in zip(U[q], U[p], strict=True)))
        solve_w = spd_solver(S)

        def solve(r):
            rx = r[:n]
            b = [r[n + 1 + p] + a * dot(kt, tuple(u * v for u, v in zip(U[p], rx, strict=True)))
                 for p in range(m)]
            dw = solve_w(b)
            dx = []
            for j, (rxj, kj) in enumerate(zip(rx, k, strict=True)):
                back = U[0][j] * dw[0]
                for Up, dp in zip(U[1:], dw[1:], strict=True):
                    back = back + Up[j] * dp
                dx.append((rxj + a * kj * back) / (1.0 + a * kj))
            return (*dx, r[n], *dw)

        return solve

    def step_error(self, y: tuple, est: tuple, fld: Field, atol: float, rtol: float, xp):
        """Scaled local error per robot (<= 1 is acceptable) from a step's error estimate ``est``
        (the embedded ROS2 or Dormand-Prince difference of dgvf.core.integrate).

        Measured in metres where it matters, against atol + rtol |phi| (loose while a robot is
        far from its path, tight once it is on it): the change of the path error
        (est_x - sum_k f_k' est_wk), the virtual coordinates, and a heading error as the position
        error it causes before the heading loop corrects it, |est_theta| |chi_xy| / k_theta.
        """
        n = self.n
        e_w = est[n + 1:n + 1 + self.m]
        err = e_w[0] * e_w[0]
        for e in e_w[1:]:
            err = err + e * e
        if not self.model.exact_transport:
            cx, cy = fld.chi_x[0], fld.chi_x[1]
            e_theta = est[n] / self.model.k_theta
            err = err + e_theta * e_theta * (cx * cx + cy * cy)
        for j, ex in enumerate(est[:n]):
            e_phi = ex
            for dk, ek in zip(fld.d, e_w, strict=True):
                e_phi = e_phi - dk[j] * ek
            err = xp.maximum(err, e_phi * e_phi)
        return xp.sqrt(err) / (atol + rtol * xp.sqrt(dot(fld.phi, fld.phi)))
