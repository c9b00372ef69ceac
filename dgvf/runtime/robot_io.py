"""A robot's pose and command on the wire, in the scenario's `plant.format`: the keys and codecs
the controller-only agent and the plant (`dgvf plant`, or a real robot) share.

- ``dgvf``: msgpack messages of dgvf.runtime.protocol on ``dgvf/<swarm>/robot/<i>/pose`` and
  ``.../cmd`` (with the sender's incarnation, sequence number and both times);
- ``rmw_zenoh`` and ``ros2dds``: ROS 2 layouts, CDR-encoded (dgvf.runtime.ros2):
  geometry_msgs/msg/PoseStamped on the robot's ``pose`` topic and geometry_msgs/msg/Twist on its
  ``cmd_vel``, in the namespace ``plant.namespace`` (``robot{i}`` by default), on the keys that
  rmw_zenoh or zenoh-bridge-ros2dds use; rmw_zenoh samples carry its attachment. Stamps are UNIX
  wall time, as a robot's clock gives them; the receiver turns them into simulated time.

A unicycle's command is (v, omega) in 2D and (v, omega, z') in 3D (Twist: linear.x, angular.z,
linear.z); a single integrator's is its velocity (Twist: linear). What a robot's sensor sees
(``robot/<i>/sensed``) is always dgvf's message: ROS has no standard layout for it.
"""

from __future__ import annotations

from dataclasses import dataclass

from dgvf.core.scenario import Scenario
from dgvf.runtime import protocol as P
from dgvf.runtime import ros2
from dgvf.runtime.clock import WALL


@dataclass(frozen=True)
class Pose:
    t_sim: float
    t_wall: float            # s, UNIX time it was measured (sent)
    p: tuple[float, ...]
    theta: float
    inc: int | None = None   # dgvf format only: ROS messages carry neither
    seq: int | None = None


@dataclass(frozen=True)
class Cmd:
    t_sim: float
    u: tuple[float, ...]


class RobotIO:
    def __init__(self, s: Scenario, i: int, epoch: float = 0.0, time_scale: float = 1.0, clock=None):
        plant = s.spec.plant
        self.clock = clock or WALL   # stamps: the wall, or a test's (dgvf.runtime.clock)
        self.i, self.n, self.format = i, s.n, plant.format
        self.epoch, self.scale = epoch, time_scale
        keys = P.Keys(s.name)
        self.unicycle = not s.robot_dynamics(i).model.exact_transport
        self.command_size = (2 if s.n == 2 else 3) if self.unicycle else s.n
        self.sensed_key = keys.robot_sensed(i)
        if self.format == "dgvf":
            self.pose_key, self.cmd_key = keys.robot_pose(i), keys.robot_cmd(i)
            self.topics = None
        else:
            self.topics = ros2.Ros2Topics(format=self.format, domain_id=plant.domain_id,
                                          namespace=plant.namespace.format(i=i))
            self.pose_key, self.cmd_key = self.topics.pose_key, self.topics.cmd_vel_key
        self._attachments = self.topics.attachments() if self.topics is not None else None
        self.inc = P.new_incarnation()
        self.seq = 0

    def sim_time(self, wall: float) -> float:
        return (wall - self.epoch) * self.scale

    def wall_time(self, t_sim: float) -> float:
        return self.epoch + t_sim / self.scale

    @property
    def attachment(self) -> bytes | None:
        """The next attachment to put with a sample (rmw_zenoh), else None."""
        if self._attachments is None:
            return None
        return self._attachments.next(round(self.clock.now() * 1e9))

    # --- poses (the plant or the robot sends, the agent receives) -------------------------------------

    def encode_pose(self, t_sim: float, p: tuple[float, ...], theta: float) -> bytes:
        if self.topics is None:
            self.seq += 1
            return P.encode(P.RobotPose(P.VERSION, self.i, self.inc, self.seq, t_sim, self.clock.now(), list(p), theta))
        z = p[2] if self.n == 3 else 0.0
        return self.topics.encode_pose_stamped(self.wall_time(t_sim), p[0], p[1], z, theta)

    def decode_pose(self, payload: bytes, validator: P.Validator) -> Pose | None:
        if self.topics is None:
            msg = validator.robot_pose(payload, self.i, self.n)
            return None if msg is None else Pose(msg.t_sim, msg.t_wall, tuple(msg.p), msg.theta, msg.inc, msg.seq)
        msg = self.topics.decode_pose_stamped(payload)
        if msg is None:
            return validator.reject("malformed")
        if not msg.finite:
            return validator.reject("not finite")
        wall = msg.stamp.to_seconds()
        return Pose(self.sim_time(wall), wall, tuple(msg.position[: self.n]), msg.yaw)

    # --- commands (the agent sends, the plant or the robot receives) ----------------------------------

    def encode_command(self, t_sim: float, u: tuple[float, ...], t_wall: float | None = None) -> bytes:
        """``t_wall``: the stamp (default: the clock now)."""
        if self.topics is None:
            self.seq += 1
            stamp = self.clock.now() if t_wall is None else t_wall
            return P.encode(P.Command(P.VERSION, self.i, self.inc, self.seq, t_sim, stamp, list(u)))
        if self.unicycle:
            vz = u[2] if len(u) == 3 else 0.0
            return self.topics.encode_twist(u[0], u[1], vz, t=self.wall_time(t_sim))
        linear = (*u, 0.0) if len(u) == 2 else tuple(u)
        return ros2.encode_twist(linear, (0.0, 0.0, 0.0))

    def decode_command(self, payload: bytes, validator: P.Validator, t_now: float) -> Cmd | None:
        """A command; ROS's Twist has no time, so it counts from its arrival (``t_now``)."""
        if self.topics is None:
            msg = validator.command(payload, self.i, self.command_size)
            return None if msg is None else Cmd(msg.t_sim, tuple(msg.u))
        msg = self.topics.decode_twist(payload)
        if msg is None:
            return validator.reject("malformed")
        if not msg.finite:
            return validator.reject("not finite")
        lin, ang = msg.linear, msg.angular
        if self.unicycle:
            u = (lin[0], ang[2]) if self.n == 2 else (lin[0], ang[2], lin[2])
        else:
            u = tuple(lin[: self.n])
        return Cmd(t_now, u)
