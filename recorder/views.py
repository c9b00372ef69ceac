"""The ROS 2 views of a run's messages: robots' poses and commands, and the target's pose, as
geometry_msgs PoseStamped and Twist (CDR, the layouts of dgvf.runtime.ros2) on ``/robot<i>/pose``,
``/robot<i>/cmd_vel`` and ``/target/pose``: what ROS 2 tools read as a bag. A robot's pose comes
from its plant (``robot/<i>/pose``) or, where the agent simulates its robot, from the agent's
telemetry (``agent/<i>/state``)."""

from __future__ import annotations

from dataclasses import dataclass

from dgvf.runtime import protocol as P
from dgvf.runtime.ros2 import cdr
from dgvf.runtime.ros2.types import POSE_STAMPED, TWIST, Time, quaternion_from_yaw

_RULE = "=" * 80
_TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
_VECTOR3 = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
ROS2_SCHEMAS = {name: text.encode() for name, text in {   # ros2msg: the type and what it nests
    POSE_STAMPED.name: "\n".join([
        "std_msgs/Header header\ngeometry_msgs/Pose pose", _RULE,
        "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id", _RULE, _TIME + _RULE,
        "MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation", _RULE,
        "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z", _RULE,
        "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"]),
    TWIST.name: "\n".join(["geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular", _RULE, _VECTOR3]),
}.items()}
FRAME = "world"


@dataclass(frozen=True)
class RosView:
    topic: str
    type_name: str
    data: bytes


def _pose(topic: str, t_wall: float, p, theta: float) -> RosView:
    z = p[2] if len(p) == 3 else 0.0
    data = cdr.encode_pose_stamped(Time.from_seconds(t_wall), FRAME, (p[0], p[1], z), quaternion_from_yaw(theta))
    return RosView(topic, POSE_STAMPED.name, data)


def ros_view(msg, i: int | None, unicycle: bool, internal_plant: bool) -> RosView | None:
    """The ROS 2 message of a decoded wire message from robot ``i`` (its key's, whatever the
    message says), or None for one that has none (or whose values a ROS 2 message cannot carry:
    the recorder keeps whatever arrived, believable or not)."""
    try:
        return _ros_view(msg, i, unicycle, internal_plant)
    except (ValueError, IndexError):   # not finite, out of range, too few components
        return None


def _ros_view(msg, i: int | None, unicycle: bool, internal_plant: bool) -> RosView | None:
    if i is None and not isinstance(msg, P.Pose):
        return None
    if isinstance(msg, P.RobotPose):
        return _pose(f"/robot{i}/pose", msg.t_wall, msg.p, msg.theta)
    if isinstance(msg, P.State) and internal_plant:
        return _pose(f"/robot{i}/pose", msg.t_wall, msg.x, msg.theta)
    if isinstance(msg, P.Pose):
        return _pose("/target/pose", msg.t_wall, msg.p, 0.0)
    if isinstance(msg, P.Command):
        u = msg.u
        if unicycle:   # (v, omega[, z'])
            linear, angular = (u[0], 0.0, u[2] if len(u) == 3 else 0.0), (0.0, 0.0, u[1])
        else:          # a velocity
            linear, angular = (u[0], u[1], u[2] if len(u) == 3 else 0.0), (0.0, 0.0, 0.0)
        return RosView(f"/robot{i}/cmd_vel", TWIST.name, cdr.encode_twist(linear, angular))
    return None
