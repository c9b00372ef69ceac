"""The robots a plant simulates: their dynamics driven by commands, as real hardware would move.

Each robot applies a command ``latency`` seconds after its time (actuation latency), saturated
to its model's limits (v_max, omega_max, climb_max of the scenario's [robot]), and stops when no
command has arrived for ``command_timeout`` (a real robot's watchdog). A unicycle moves on the
exact arc of constant (v, omega) over a step; a single integrator in a straight line. Measured
poses carry seeded Gaussian noise. The sensor of robot i sees the robots within
``sensing_range``: their positions relative to robot i, their headings and their velocities (as
a motion-capture system reports them; without noise).

Times are simulated seconds on the shared clock; plain Python floats (no numpy).
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass, field
from types import MappingProxyType

from dgvf.core.kinematics import move, saturate
from dgvf.core.scenario import Scenario


@dataclass
class Robot:
    n: int
    unicycle: bool
    x: list[float]
    theta: float
    v_max: float = math.inf
    omega_max: float = math.inf
    climb_max: float = math.inf
    latency: float = 0.0
    command_timeout: float = 0.3
    u: tuple[float, ...] = ()
    last_command: float = -math.inf      # sim time the last command counts from (its stamp, at most now)
    last_stamp: float = -math.inf        # the newest command stamp taken (older ones arrive stale)
    queue: deque = field(default_factory=deque)   # (t_apply, u)
    stopped: bool = True
    late: int = 0           # commands that came after the moment they were to act
    superseded: int = 0     # commands that never acted: a newer one was due by the time they came
    watchdog: int = 0       # times the watchdog stopped the robot (no command for command_timeout)

    def saturate(self, u: tuple[float, ...]) -> tuple[float, ...]:
        return saturate(u, self.unicycle, self.v_max, self.omega_max, self.climb_max)

    def command(self, t: float, u: tuple[float, ...]) -> None:
        """A command arriving at simulated time t; it acts from t + latency."""
        self.last_command = t
        self.queue.append((t + self.latency, self.saturate(u)))

    def velocity(self) -> list[float]:
        """The robot's present velocity in the world frame and its turn rate: [vx, vy(, vz), omega]."""
        if self.stopped:
            return [0.0] * (self.n + 1)
        if not self.unicycle:
            return [*self.u, 0.0]
        v = self.u[0]
        out = [v * math.cos(self.theta), v * math.sin(self.theta)]
        if self.n == 3:   # a 3D unicycle's command is (v, omega, z')
            out.append(self.u[2])
        return [*out, self.u[1]]

    def take(self, t: float, first: bool = True) -> None:
        """The command in force at t (``u``, or ``stopped``): the due ones taken, in order.
        ``first``: t is where a step starts, so a command due before it came late."""
        due = 0
        while self.queue and self.queue[0][0] <= t + 1e-12:
            t_acts, self.u = self.queue.popleft()
            due += 1
            if first and t_acts < t - 1e-9:
                self.late += 1
        self.superseded += max(0, due - 1)
        was = self.stopped
        self.stopped = t - self.last_command > self.command_timeout or not self.u
        if self.stopped and not was:
            self.watchdog += 1

    def next_change(self) -> float:
        """The first time ``take`` may change what is in force: the next command due, or (for a
        moving robot) its watchdog."""
        due = self.queue[0][0] if self.queue else math.inf
        return min(due, self.last_command + self.command_timeout) if not self.stopped else due

    def step(self, t: float, dt: float) -> None:
        """Move from t to t + dt, each command from the moment it acts (within the step too)."""
        end = t + dt
        first = True
        while True:
            self.take(t, first)
            first = False
            until = min(end, self.queue[0][0]) if self.queue else end
            if not self.stopped and until > t:
                x, self.theta = move(tuple(self.x), self.theta, self.u, until - t, self.unicycle)
                self.x[:] = x
            if until >= end:
                return
            t = until


class Fleet:
    # robots without bodies: nothing touches, nothing diverges (plant/physics.py counts both)
    collisions = contact_steps = MappingProxyType({})   # (i, j) -> contacts begun, physics steps in contact
    resets = 0

    def __init__(self, s: Scenario):
        plant = s.spec.plant
        self.s, self.n = s, s.n
        self.robots = []
        for i in range(s.count):
            m = s.robot_dynamics(i).model
            y = s.initial_state(i)
            unicycle = not m.exact_transport
            self.robots.append(Robot(
                s.n, unicycle, list(y[: s.n]), y[s.n] if unicycle else 0.0, v_max=m.v_max,
                omega_max=getattr(m, "omega_max", math.inf), climb_max=getattr(m, "climb_max", math.inf),
                latency=plant.latency_ms / 1000.0, command_timeout=plant.command_timeout))
        self.noise = [random.Random(f"{s.spec.seed}/plant/{i}") for i in range(s.count)]
        self.pose_std, self.heading_std = plant.pose_noise_std, plant.heading_noise_std
        self.sensing_range = s.spec.safety.sensing_range

    def step(self, t: float, dt: float) -> None:
        for r in self.robots:
            r.step(t, dt)

    def measured(self, i: int) -> tuple[tuple[float, ...], float]:
        """Robot i's pose as the motion capture reports it (with noise)."""
        r, rng = self.robots[i], self.noise[i]
        p = tuple(c + rng.gauss(0.0, self.pose_std) for c in r.x) if self.pose_std else tuple(r.x)
        theta = r.theta + rng.gauss(0.0, self.heading_std) if self.heading_std else r.theta
        return p, theta

    def sensed(self, i: int, poses: list[tuple[tuple[float, ...], float]]) -> list[list[float]]:
        """What robot i's sensor sees, from the measured poses: [dx, dy(, dz), theta, vx, vy(, vz),
        omega] per robot in range (velocities in the world frame)."""
        pi = poses[i][0]
        out = []
        for j, (pj, th) in enumerate(poses):
            if j != i:
                d = [a - b for a, b in zip(pj, pi, strict=True)]
                if math.sqrt(sum(c * c for c in d)) <= self.sensing_range:
                    out.append([*d, th, *self.velocity(j)])
        return out

    def velocity(self, i: int) -> list[float]:
        """Robot i's velocity in the world frame and its turn rate: [vx, vy(, vz), omega]."""
        return self.robots[i].velocity()

    def own(self, i: int, poses: list[tuple[tuple[float, ...], float]]) -> list[float]:
        """Robot i as its sensor measures itself: [theta, vx, vy(, vz), omega] (the heading of
        the measured pose, as the others see it)."""
        return [poses[i][1], *self.velocity(i)]

    def min_distance(self) -> float:
        pts = [r.x for r in self.robots]
        return min((math.dist(a, b) for k, a in enumerate(pts) for b in pts[k + 1:]), default=math.inf)
