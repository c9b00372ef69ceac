"""The controller-only agent's robot: its measured pose in, its command out (external plant).

Every tick the agent takes the newest admitted pose of its robot (from `dgvf plant`, a motion
capture system or the robot's odometry, in the scenario's `plant.format`), puts it into the
closed loop, computes the command of its model from the field at that pose (a unicycle's
(v, omega[, z']), a single integrator's velocity), passes it through the safety filter when the
scenario asks for one (dgvf.core.safety, from the robots the sensor sees), and publishes it on
the robot's command key.

The pose is predicted to the present: a measured pose is already some time old (the motion
capture's period and the network), and a robot moving metres per tick is not where it was seen.
The agent knows what the robot has done since, the commands it sent (acting after
`plant.latency_ms`, clipped to the model's limits as the robot clips them), and moves the
measured pose along them (dgvf.core.kinematics).

Stale poses: the last pose is held for `plant.pose_timeout`; after that the robot is told to
stop (a zero command, every tick), because a real robot must not run on with an old command, and
the telemetry says so (`stopped`). The first fresh pose starts it again. With the safety filter
on, the same holds for what the sensor sees: no sensing, no motion.
"""

from __future__ import annotations

import math
from collections import deque

from dgvf.core.kinematics import command_between, move, saturate
from dgvf.core.safety import SafetyFilter, horizon, point_velocity, unicycle_point, unicycle_to_point
from dgvf.core.scenario import Scenario
from dgvf.runtime.admission import PoseAdmission
from dgvf.runtime.protocol import Validator
from dgvf.runtime.robot_io import RobotIO

POSE_RING, SENSED_RING = 8, 4


class Robot:
    def __init__(self, s: Scenario, i: int, limits, lead: float, validator: Validator, rejected, clock=None):
        plant, safety = s.spec.plant, s.spec.safety
        self.s, self.i, self.n = s, i, s.n
        self.io = RobotIO(s, i, clock=clock)
        self.validator = validator
        self.rejected = rejected
        self.unicycle = self.io.unicycle
        self.admission = PoseAdmission(limits, limits.robot_speed, plant.pose_noise_std, lead,
                                       1.0 / plant.pose_rate_hz)
        self.pose_timeout = plant.pose_timeout
        self.latency = plant.latency_ms / 1000.0
        self.period = 1.0 / s.spec.network.rate_hz
        model = s.robot_dynamics(i).model
        self.v_max = model.v_max
        self.omega_max = getattr(model, "omega_max", math.inf)
        self.climb_max = getattr(model, "climb_max", math.inf)
        # the commands sent, (t_acts, u as the robot executes it): enough for the oldest usable pose
        self.history = deque(maxlen=math.ceil((self.pose_timeout + self.latency) / self.period) + 2)
        self.pose = None            # the newest admitted pose (robot_io.Pose)
        self.sensed = None          # the newest Sensed message from the robot's sensor
        self.filter = None
        if safety.distance > 0:
            self.filter = SafetyFilter(safety.distance, safety.gamma,
                                       lookahead=safety.lookahead if self.unicycle else 0.0,
                                       sensing_range=safety.sensing_range,
                                       stop_horizon=horizon(1.0 / safety.sensed_rate_hz, self.latency, self.period))
        self.share_motion = safety.share_motion
        self.stopped = True         # no fresh pose: the robot is told to stop
        self.stopped_ticks = 0      # ticks it was told so (before its first pose too)
        self.filtered = self.sidesteps = 0   # ticks the filter changed the command, or broke a deadlock
        self.nearest = math.inf     # m, the closest robot the sensor saw last

    def attach(self, net) -> None:
        """The robot's keys on ``net`` (dgvf.runtime.transport)."""
        self.pose_sub = net.ring(self.io.pose_key, POSE_RING)
        self.sensed_sub = net.ring(self.io.sensed_key, SENSED_RING) if self.filter is not None else None
        # not express: the router batches every robot's command towards one plant (a motion-capture
        # bridge, say); express, 82 of them at once overflowed that link's queue and were dropped
        # in bursts long enough for the robots' watchdogs to stop them
        self.cmd_pub = net.publisher(self.io.cmd_key, realtime=True)

    def receive(self, now: float, t: float) -> None:
        for payload in self.pose_sub.payloads():
            self.accept_pose(payload, now, t)
        if self.sensed_sub is not None:
            for payload in self.sensed_sub.payloads():
                self.accept_sensed(payload, t)

    def accept_pose(self, payload: bytes, now: float, t: float) -> str | None:
        pose = self.io.decode_pose(payload, self.validator)
        if pose is None:
            return self.validator.last
        reason = self.admission.check(pose, t, now)
        if reason is not None:
            self.rejected[reason] += 1
            return reason
        self.admission.admit(pose)
        if self.pose is None or pose.t_sim > self.pose.t_sim:
            self.pose = pose
        return None

    def accept_sensed(self, payload: bytes, t: float) -> None:
        msg = self.validator.sensed(payload, self.i, self.n)
        if msg is None:
            return
        n = self.n
        moving = [o[n + 1:] for o in msg.others if len(o) > n + 1] + ([msg.own[1:]] if msg.own else [])
        if not all(self._believable(v) for v in moving):
            self.rejected["out of range"] += 1
        elif msg.t_sim <= t + self.admission.lead and (
                self.sensed is None or msg.t_sim > self.sensed.t_sim):  # never back to an older view
            self.sensed = msg

    def _believable(self, velocity: list[float]) -> bool:
        """A sensed velocity and turn rate ([vx, vy(, vz), omega]) a robot can have: its speed
        within the robots' pose bound and, for unicycles, its turn moving the lookahead point no
        faster."""
        bound = self.admission.speed
        speed = math.sqrt(sum(c * c for c in velocity[:-1]))
        la = self.filter.lookahead if self.filter is not None else 0.0
        return speed <= bound and la * abs(velocity[-1]) <= bound

    def fresh(self, t: float) -> bool:
        """Whether the pose (and, with the filter, the sensing) is recent enough to act on; also
        sets ``stopped``."""
        timeout = self.pose_timeout
        blind = self.filter is not None and (self.sensed is None or t - self.sensed.t_sim > timeout)
        self.stopped = self.pose is None or t - self.pose.t_sim > timeout or blind
        self.stopped_ticks += self.stopped
        return not self.stopped

    def predicted(self, t: float) -> tuple[tuple[float, ...], float]:
        """The measured pose moved to time t along the commands in force since it was taken."""
        x, theta, s = self.pose.p, self.pose.theta, self.pose.t_sim
        u = None
        for t_acts, uc in self.history:
            if t_acts <= s:
                u = uc
                continue
            if t_acts >= t:
                break
            if u is not None:
                x, theta = move(x, theta, u, t_acts - s, self.unicycle)
            s, u = t_acts, uc
        if u is not None and t > s:
            x, theta = move(x, theta, u, t - s, self.unicycle)
        return x, theta

    def command(self, loop, t: float, ready: bool, start: tuple) -> tuple[float, ...]:
        """The command for the tick from t: the motion the closed loop made over it from
        ``start`` (the predicted pose), filtered; zero when the loop is not ready, the pose or
        sensing is stale or the field cannot be evaluated. Every command is remembered as the
        robot will execute it, for ``predicted``."""
        u = self._command(loop, t, start) if ready and not self.stopped else None
        if u is None:
            u = (0.0,) * self.io.command_size
        self.history.append((t + self.latency, saturate(u, self.unicycle, self.v_max, self.omega_max, self.climb_max)))
        return u

    def _command(self, loop, t: float, start: tuple) -> tuple[float, ...] | None:
        # A robot holds a command for the whole tick: the field at the tick's start, held, leaves
        # the continuous trajectory by about |x''| T^2 / 2 a tick (millimetres at metres per
        # second). The loop has just integrated the field over the tick; the command that makes
        # the same move lands the robot on that trajectory (exactly without actuation latency;
        # with a latency L it acts L late, about L T |x''| a tick, which the next pose corrects).
        if loop.holding:     # the step was refused: the field where the robot is
            u = loop.command(t)
        else:
            n, y = self.n, loop.y
            u = command_between(start[:n], start[n], y[:n], y[n], self.period, self.unicycle)
        if u is None or self.filter is None:
            return u
        return self._filter(u, start, t)

    def _filter(self, u: tuple[float, ...], y: tuple, t: float) -> tuple[float, ...]:
        msg = self.sensed
        others, sensed_self = msg.others, msg.own
        # the command acts after the latency and holds for a period; the positions are already old
        tau = horizon(t - msg.t_sim, self.latency, self.period)
        n, la = self.n, self.filter.lookahead
        # velocities only where the sensor measured both robots of a pair: both then decide alike
        own = tuple(sensed_self[1:n + 1]) if sensed_self and self.share_motion else None
        theirs = [tuple(o[n + 1:2 * n + 1]) if own is not None and len(o) > n + 1 else None for o in others]
        if self.unicycle:  # filter the point ahead of the robot, which moves like a single integrator
            theta = y[n]
            ux, uy = unicycle_to_point(u[0], u[1], theta, la)
            u_point = (ux, uy) if n == 2 else (ux, uy, u[2])
            # the geometry as the others see it: our heading as sensed, where it was sensed
            seen = sensed_self[0] if own is not None else theta
            mine = unicycle_point(0.0, 0.0, seen, la)
            if own is not None:
                own = point_velocity(own, sensed_self[n + 1], seen, la)
            rel = []
            for k, o in enumerate(others):
                jx, jy = unicycle_point(o[0], o[1], o[n], la)  # the other's point, relative to our centre
                rel.append((jx - mine[0], jy - mine[1], *o[2:n]))
                if theirs[k] is not None:
                    theirs[k] = point_velocity(theirs[k], o[2 * n + 1], o[n], la)
        else:
            u_point, rel = u, [tuple(o[:n]) for o in others]
        out = self.filter(u_point, rel, tau, own, theirs)
        self.nearest = out.nearest
        if out.active or out.u != tuple(u_point):
            self.filtered += 1
        if out.sidestep:
            self.sidesteps += 1
        if not self.unicycle:
            return out.u
        return self.filter.unicycle(out, y[n], self.v_max, self.omega_max, self.climb_max)
