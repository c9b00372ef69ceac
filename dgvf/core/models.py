"""Robot models and the closed loop of the field with a model.

State layout, for one robot (floats) or a group (arrays), in one tuple:
    (x_1, ..., x_n, theta, w1, w2)
theta is the heading of a unicycle; a single integrator carries it unchanged.

Models:
- SingleIntegrator: x' = sat(chi_x, v_max).
- Unicycle (paper section IV): v = min(|chi_xy|, v_max), theta_d = atan2(chi_y, chi_x),
  omega = k_theta wrap(theta_d - theta) (the paper's proportional law) or, with
  ``heading_law = "feed_forward"``, plus theta_d' (no steady lag on curving orbits);
  z' = v chi_z / |chi_xy| (the paper's u_z) when n = 3. omega and z' are saturated.
Both: w1' = chi_w1 + c1, w2' = chi_w2 + c2 (c: the coordination terms, computed by the caller).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from dgvf.core.backend import dot, wrap_angle
from dgvf.core.curves import Curve
from dgvf.core.field import Field, guiding_field

_TINY = 1e-12


@dataclass(frozen=True)
class SingleIntegrator:
    v_max: float = math.inf  # m/s, saturation of |x'|

    # x' = chi_x: on the path the feed-forward's flow is known exactly (Dynamics.transport), and
    # the rest is the stiff relaxation solved implicitly (dgvf.core.integrate.split_step)
    exact_transport = True

    def motion(self, x, theta, fld: Field, dw1, dw2, v_ff, k, speeds, xp):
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

    def motion(self, x, theta, fld: Field, dw1, dw2, v_ff, k, speeds, xp):
        n = len(x)
        cx, cy = fld.chi_x[0], fld.chi_x[1]
        speed = xp.sqrt(cx * cx + cy * cy)
        safe = xp.maximum(speed, _TINY)
        v = xp.minimum(speed, self.v_max) if self.v_max < math.inf else speed
        dx = [v * xp.cos(theta), v * xp.sin(theta)]
        if n == 3:
            dz = v * fld.chi_x[2] / safe
            dx.append(xp.clip(dz, -self.climb_max, self.climb_max) if self.climb_max < math.inf else dz)
        omega = self.k_theta * wrap_angle(xp.atan2(cy, cx) - theta, xp)
        if self.heading_law == "feed_forward":
            # theta_d' = (chi_x chi_y' - chi_y chi_x') / |chi_xy|^2, with chi' the time derivative of
            # chi_x along the motion: chi' = w1*' f'' w1' + w2*' g'' w2' - K (x' - f' w1' - g' w2' - v_T).
            rate = []
            for j in range(2):
                phi_rate = dx[j] - fld.df[j] * dw1 - fld.dg[j] * dw2
                if v_ff is not None:
                    phi_rate = phi_rate - v_ff[j]
                rate.append(speeds[0] * fld.ddf[j] * dw1 + speeds[1] * fld.ddg[j] * dw2
                            - k[j] * phi_rate)
            omega = omega + (cx * rate[1] - cy * rate[0]) / (safe * safe)
        if self.omega_max < math.inf:
            omega = xp.clip(omega, -self.omega_max, self.omega_max)
        return tuple(dx), omega


Model = SingleIntegrator | Unicycle


@dataclass(frozen=True)
class Dynamics:
    """The closed loop for robots that share f, g, gains and model: one robot or a whole group.

    ``f = None`` means the interception part is the target's estimated position, supplied per call
    as ``target = (p_hat, v_hat)``; with ``target_feed_forward`` v_hat is added to chi_x.
    """

    n: int
    model: Model
    f: Curve | None
    g: Curve
    k: tuple                 # path gains k_1..k_n (1/s)
    kc1: float               # coordination gains
    kc2: float
    w1_speed: float          # desired parametric speeds w1*', w2*' (1/s)
    w2_speed: float
    target_feed_forward: bool = False

    def field(self, state: tuple, target, xp) -> Field:
        n = self.n
        x, w1, w2 = state[:n], state[n + 1], state[n + 2]
        if self.f is None:
            p_hat, v_hat = target
            f_jet = (tuple(p_hat) + (0.0,) * (3 - n), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
            v_ff = v_hat if self.target_feed_forward else None
        else:
            f_jet = self.f.jet(w1, xp)
            v_ff = None
        return guiding_field(x, f_jet, self.g.jet(w2, xp), self.k, self.w1_speed, self.w2_speed, v_ff)

    def rates(self, state: tuple, c1, c2, target, xp) -> tuple[tuple, Field]:
        """The full state derivative (x', theta', w1', w2') and the field, for coordination terms c."""
        n = self.n
        fld = self.field(state, target, xp)
        dw1 = fld.chi_w1 + c1
        dw2 = fld.chi_w2 + c2
        dx, dtheta = self.model.motion(state[:n], state[n], fld, dw1, dw2, self._v_ff(target),
                                       self.k, (self.w1_speed, self.w2_speed), xp)
        return (*dx, dtheta, dw1, dw2), fld

    def _v_ff(self, target):
        return target[1] if (self.f is None and self.target_feed_forward) else None

    # --- integration: exact transport + implicit relaxation (see dgvf.core.integrate) ---------------

    def transport(self, state: tuple, dt: float, target, xp) -> tuple:
        """Exact flow of the feed-forward part over dt (single integrators; others unchanged).

        On the path the field is the feed-forward x' = w1*' f' + w2*' g' + v_ff, w' = w*', whose
        flow is known: w += w*' dt and x += f(w1 + w1*' dt) - f(w1) + g(w2 + w2*' dt) - g(w2)
        + v_ff dt. Moving robots along it exactly keeps phi unchanged at any step size.
        """
        if not self.model.exact_transport:
            return state
        n = self.n
        w1, w2 = state[n + 1], state[n + 2]
        w1_new, w2_new = w1 + self.w1_speed * dt, w2 + self.w2_speed * dt
        g0, g1 = self.g.jet(w2, xp)[0], self.g.jet(w2_new, xp)[0]
        if self.f is None:
            v = self._v_ff(target)
            shift = tuple(b - a + (v[j] * dt if v is not None else 0.0)
                          for j, (a, b) in enumerate(zip(g0[:n], g1[:n], strict=True)))
        else:
            f0, f1 = self.f.jet(w1, xp)[0], self.f.jet(w1_new, xp)[0]
            shift = tuple(fb - fa + gb - ga for fa, fb, ga, gb in zip(f0[:n], f1[:n], g0[:n], g1[:n]))
        return (*(xj + d for xj, d in zip(state[:n], shift, strict=True)), state[n], w1_new, w2_new)

    def relaxation_rates(self, state: tuple, c1, c2, target, xp) -> tuple[tuple, Field]:
        """The state derivative minus the transport: -K phi (with saturation) and the w terms.

        Zero on the path with coordination met, so the implicit step has nothing to get wrong there.
        """
        F, fld = self.rates(state, c1, c2, target, xp)
        if not self.model.exact_transport:
            return F, fld
        n = self.n
        v = self._v_ff(target)
        transport_x = tuple(self.w1_speed * a + self.w2_speed * b + (v[j] if v is not None else 0.0)
                            for j, (a, b) in enumerate(zip(fld.df, fld.dg, strict=True)))
        rx = tuple(fx - tx for fx, tx in zip(F[:n], transport_x, strict=True))
        return (*rx, F[n], F[n + 1] - self.w1_speed, F[n + 2] - self.w2_speed), fld

    def solver(self, fld: Field, degree, a: float, xp):
        """r -> (I - a W)^{-1} r for the relaxation of single integrators (see dgvf.core.integrate).

        W = -grad(Phi)^T K grad(Phi) - diag(0, kc1 d, kc2 d), grad(Phi) = [I, -f', -g'], d the
        robot's degree (neighbours enter explicitly through F): the relaxation's Jacobian except
        the sum_j k_j phi_j f_j'' terms, which vanish on the path and, far from it, make W
        indefinite. The Schur complement on (w1, w2) is 2x2 and symmetric positive definite, so
        the solve is closed-form, elementwise over robots, and never singular.
        """
        if not self.model.exact_transport:
            raise ValueError("the implicit relaxation step is for single integrators")
        n = self.n
        k = self.k
        U1, U2 = fld.df, fld.dg
        kt = tuple(kj / (1.0 + a * kj) for kj in k)  # eliminating x: K (I + aK)^{-1}
        s11 = 1.0 + a * (self.kc1 * degree + dot(kt, tuple(u * u for u in U1)))
        s22 = 1.0 + a * (self.kc2 * degree + dot(kt, tuple(u * u for u in U2)))
        s12 = a * dot(kt, tuple(u * v for u, v in zip(U1, U2, strict=True)))
        det = s11 * s22 - s12 * s12

        def solve(r):
            rx = r[:n]
            b1 = r[n + 1] + a * dot(kt, tuple(u * v for u, v in zip(U1, rx, strict=True)))
            b2 = r[n + 2] + a * dot(kt, tuple(u * v for u, v in zip(U2, rx, strict=True)))
            d1 = (s22 * b1 - s12 * b2) / det
            d2 = (s11 * b2 - s12 * b1) / det
            dx = tuple((rxj + a * kj * (u1 * d1 + u2 * d2)) / (1.0 + a * kj)
                       for rxj, kj, u1, u2 in zip(rx, k, U1, U2, strict=True))
            return (*dx, r[n], d1, d2)

        return solve

    def step_error(self, y: tuple, est: tuple, fld: Field, atol: float, rtol: float, xp):
        """Scaled local error per robot (<= 1 is acceptable) from a step's error estimate ``est``
        (the embedded ROS2 or Dormand-Prince difference of dgvf.core.integrate).

        Measured in metres where it matters, against atol + rtol |phi| (loose while a robot is
        far from its path, tight once it is on it): the change of the path error
        (est_x - f' est_w1 - g' est_w2), the virtual coordinates, and a heading error as the
        position error it causes before the heading loop corrects it, |est_theta| |chi_xy| / k_theta.
        """
        n = self.n
        e_w1, e_w2 = est[n + 1], est[n + 2]
        err = e_w1 * e_w1 + e_w2 * e_w2
        if not self.model.exact_transport:
            cx, cy = fld.chi_x[0], fld.chi_x[1]
            e_theta = est[n] / self.model.k_theta
            err = err + e_theta * e_theta * (cx * cx + cy * cy)
        for ex, u1, u2 in zip(est[:n], fld.df, fld.dg, strict=True):
            e_phi = ex - u1 * e_w1 - u2 * e_w2
            err = xp.maximum(err, e_phi * e_phi)
        return xp.sqrt(err) / (atol + rtol * xp.sqrt(dot(fld.phi, fld.phi)))
