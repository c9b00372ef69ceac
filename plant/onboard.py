"""The controllers a real robot carries onboard, as the physics plant (plant/physics.py) runs them:
compiled loops (numba) over the whole fleet, each at its own rate. Parameters are the scenario's
[plant.ground] and [plant.quadrotor] (dgvf.core.scenario.schema)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

GRAVITY = 9.81


class WheelSpeedPI:
    """A ground robot's motor controller: the Twist (v, omega) gives each wheel its speed, a PI
    loop per wheel gives the motor's torque, clipped to its limit. The integral is held while the
    torque is clipped (anti-windup), so a robot let go of a wall does not lurch. Compiled, as the
    quadrotor's cascade is (below)."""

    def __init__(self, count: int, p, dt: float):
        self.p, self.dt = p, dt
        self.integral = np.zeros((count, 2))
        self.out = np.zeros((count, 2))

    def torques(self, twist: np.ndarray, speed: np.ndarray) -> np.ndarray:
        """Motor torques (N, 2: left, right) for the Twists (N, 2: v, omega) and wheel speeds (N, 2, rad/s)."""
        p = self.p
        _wheel_loop(twist, speed, self.integral, p.wheel_radius, p.wheel_track / 2, p.kp, p.ki, p.wheel_torque_max,
                    self.dt, self.out)
        return self.out


@njit(cache=True)
def _wheel_loop(twist, speed, integral, radius, half_track, kp, ki, limit, dt, out):
    for n in range(twist.shape[0]):
        v, omega = twist[n, 0], twist[n, 1]
        for side, sign in ((0, -1.0), (1, 1.0)):    # left, right
            error = (v + sign * omega * half_track) / radius - speed[n, side]
            trial = integral[n, side] + error * dt
            tau = kp * error + ki * trial
            if abs(tau) > limit:
                tau = min(max(tau, -limit), limit)
            else:
                integral[n, side] = trial
            out[n, side] = tau


@njit(cache=True)
def any_near(x, reach):
    """Whether any two of the points x (N, 3) are within ``reach`` of each other."""
    r2 = reach * reach
    for i in range(x.shape[0]):
        for j in range(i + 1, x.shape[0]):
            d2 = 0.0
            for c in range(3):
                d2 += (x[i, c] - x[j, c]) ** 2
            if d2 <= r2:
                return True
    return False


def allocation(arm: float, c: float) -> np.ndarray:
    """Rotor thrusts (4) -> [total thrust, torque x, y, z] for the plus configuration of
    plant/models/quadrotor.xml (rotor k at arm (cos k pi/2, sin k pi/2), drag torque sign (-1)^k)."""
    return np.array([[1.0, 1.0, 1.0, 1.0],
                     [0.0, arm, 0.0, -arm],
                     [-arm, 0.0, arm, 0.0],
                     [c, -c, c, -c]])


class QuadrotorCascade:
    """A quadrotor's flight controller, the cascade of PX4 or a Crazyflie: the velocity loop
    (``velocity``, at its rate) turns the velocity setpoint into a desired acceleration, whose
    direction is the thrust's, its tilt limited; the attitude loop (``thrusts``, at its rate) turns
    the attitude that points the thrust there (heading held) into body-rate setpoints and those
    into torques (the geometric attitude error of Lee, Leok and McClamroch 2010), and allocates
    thrust and torques to the four rotors, clipped to [0, thrust_max]. Compiled (numba): the loop
    runs every physics step for every robot, and numpy's cost per call (~10 us) over a few
    hundred flops per robot would be the plant's whole budget."""

    def __init__(self, count: int, q, dt_velocity: float, yaw: np.ndarray):
        self.q, self.dt = q, dt_velocity
        self.J = np.array(q.inertia, dtype=float)
        self.mix = np.linalg.inv(allocation(q.arm, q.torque_coefficient))
        self.yaw = np.asarray(yaw, dtype=float).copy()
        self.integral = np.zeros((count, 3))
        self.accel = np.tile([0.0, 0.0, GRAVITY], (count, 1))   # hover until told otherwise
        self.out = np.zeros((count, 4))

    def velocity(self, setpoint: np.ndarray, v: np.ndarray) -> None:
        q = self.q
        _velocity_loop(setpoint, v, self.integral, self.accel, q.velocity_gain, q.velocity_integral,
                       0.5 * GRAVITY / max(q.velocity_integral, 1e-9), math.tan(q.tilt_max), self.dt)

    def thrusts(self, quat: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """Rotor thrusts (N, 4) from the orientations (N, 4: w, x, y, z) and body rates (N, 3)."""
        q = self.q
        _attitude_loop(quat, omega, self.accel, self.yaw, self.J, q.mass, q.attitude_gain, q.rate_gain,
                       self.mix, q.thrust_max, self.out)
        return self.out


@njit(cache=True)
def _velocity_loop(setpoint, v, integral, accel, gain, gain_i, bound, tan_tilt, dt):
    for n in range(setpoint.shape[0]):
        for c in range(3):
            e = setpoint[n, c] - v[n, c]
            integral[n, c] = min(max(integral[n, c] + e * dt, -bound), bound)   # the integral: half of g at most
            accel[n, c] = gain * e + gain_i * integral[n, c]
        accel[n, 2] = max(accel[n, 2] + GRAVITY, 0.2 * GRAVITY)   # never command a fall through zero thrust
        horizontal = math.hypot(accel[n, 0], accel[n, 1])
        most = accel[n, 2] * tan_tilt
        if horizontal > most:
            accel[n, 0] *= most / horizontal
            accel[n, 1] *= most / horizontal


@njit(cache=True)
def _attitude_loop(quat, omega, accel, yaw, J, mass, k_att, k_rate, mix, thrust_max, out):
    R = np.empty((3, 3))
    Rd = np.empty((3, 3))
    wrench = np.empty(4)
    for n in range(quat.shape[0]):
        w, x, y, z = quat[n, 0], quat[n, 1], quat[n, 2], quat[n, 3]
        R[0, 0], R[0, 1], R[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
        R[1, 0], R[1, 1], R[1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
        R[2, 0], R[2, 1], R[2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
        a = accel[n]
        norm = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
        b3 = a / norm                                              # the thrust's direction
        h = np.array([math.cos(yaw[n]), math.sin(yaw[n]), 0.0])    # the heading held
        b2 = np.cross(b3, h)
        b2 /= math.sqrt(b2[0] * b2[0] + b2[1] * b2[1] + b2[2] * b2[2])
        b1 = np.cross(b2, b3)
        Rd[:, 0], Rd[:, 1], Rd[:, 2] = b1, b2, b3
        # e_R = (Rd^T R - R^T Rd)^vee / 2 (no BLAS in the plant: the products written out)
        e_R = np.empty(3)
        for c, (i, j) in enumerate(((2, 1), (0, 2), (1, 0))):
            e = 0.0
            for k in range(3):
                e += Rd[k, i] * R[k, j] - R[k, i] * Rd[k, j]
            e_R[c] = 0.5 * e
        rate = -k_att * e_R - omega[n]
        Jw = J * omega[n]
        torque = J * k_rate * rate + np.cross(omega[n], Jw)
        wrench[0] = mass * (a[0] * R[0, 2] + a[1] * R[1, 2] + a[2] * R[2, 2])   # along the body's z
        wrench[1:] = torque
        for r in range(4):
            f = 0.0
            for k in range(4):
                f += mix[r, k] * wrench[k]
            out[n, r] = min(max(f, 0.0), thrust_max)
