"""The ROS 2 types dgvf speaks (geometry_msgs Twist, TwistStamped, PoseStamped), their DDS
names and type hashes, and the decoded messages as named tuples."""

from __future__ import annotations

import math
from typing import NamedTuple

NANOSECONDS_PER_SECOND = 10**9
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1

Vector3 = tuple[float, float, float]
Quaternion = tuple[float, float, float, float]   # x, y, z, w



class MessageType(NamedTuple):
    """A ROS 2 message type as the two key formats name it."""

    name: str         # "geometry_msgs/msg/Twist"
    dds_name: str     # "geometry_msgs::msg::dds_::Twist_", the type part of an rmw_zenoh key
    type_hash: str    # REP-2016 "RIHS01_<sha256 hex>", the last part of an rmw_zenoh key


def dds_type_name(name: str) -> str:
    """``pkg/msg/Name`` as rmw_zenoh's ``_create_type_name`` writes it:
    ``pkg::msg::dds_::Name_``."""
    parts = name.split("/")
    if len(parts) != 3 or not all(parts) or parts[1] != "msg":
        raise ValueError(f"not a ROS 2 message type name (package/msg/Name): {name!r}")
    return f"{parts[0]}::msg::dds_::{parts[2]}_"


# RIHS01 hashes for Iron, Jazzy, Kilted and Rolling (the definitions did not change between
# them). Computed by rosbags' Typestore.hash_rihs01 (REP-2016) from its Jazzy typestore; that
# computation gives std_msgs/msg/String the hash of rmw_zenoh's design.md examples
# (tests/test_ros2.py checks both).
TWIST = MessageType(
    "geometry_msgs/msg/Twist", "geometry_msgs::msg::dds_::Twist_",
    "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a")
TWIST_STAMPED = MessageType(
    "geometry_msgs/msg/TwistStamped", "geometry_msgs::msg::dds_::TwistStamped_",
    "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64")
POSE_STAMPED = MessageType(
    "geometry_msgs/msg/PoseStamped", "geometry_msgs::msg::dds_::PoseStamped_",
    "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8")

# What rmw_zenoh on Humble (no type hashes) is reported to put in place of the hash.
TYPE_HASH_NOT_SUPPORTED = "TypeHashNotSupported"




class Time(NamedTuple):
    """builtin_interfaces/msg/Time: int32 sec, uint32 nanosec (< 10**9)."""

    sec: int
    nanosec: int

    @classmethod
    def from_seconds(cls, t: float) -> Time:
        """The stamp of t seconds (rounded to the nanosecond); ValueError if not finite or if
        the seconds do not fit an int32."""
        if not math.isfinite(t):
            raise ValueError(f"time stamp is not finite: {t!r}")
        sec = math.floor(t)
        nanosec = round((t - sec) * NANOSECONDS_PER_SECOND)
        if nanosec >= NANOSECONDS_PER_SECOND:
            sec, nanosec = sec + 1, nanosec - NANOSECONDS_PER_SECOND
        if not INT32_MIN <= sec <= INT32_MAX:
            raise ValueError(f"time stamp {t!r} s does not fit builtin_interfaces/Time (int32 sec)")
        return cls(sec, nanosec)

    def to_seconds(self) -> float:
        return self.sec + self.nanosec * 1e-9


class Twist(NamedTuple):
    """geometry_msgs/msg/Twist: linear and angular velocity (m/s, rad/s)."""

    linear: Vector3
    angular: Vector3

    @property
    def finite(self) -> bool:
        return all(map(math.isfinite, self.linear + self.angular))


class TwistStamped(NamedTuple):
    """geometry_msgs/msg/TwistStamped: a std_msgs/Header and a Twist."""

    stamp: Time
    frame_id: str
    twist: Twist

    @property
    def finite(self) -> bool:
        return self.twist.finite


class PoseStamped(NamedTuple):
    """geometry_msgs/msg/PoseStamped: a std_msgs/Header, a position and an orientation
    quaternion (x, y, z, w)."""

    stamp: Time
    frame_id: str
    position: Vector3
    orientation: Quaternion

    @property
    def finite(self) -> bool:
        return all(map(math.isfinite, self.position + self.orientation))

    @property
    def yaw(self) -> float:
        return yaw_from_quaternion(*self.orientation)


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """The rotation about z (rad, in [-pi, pi]) of a quaternion, for a robot in the plane.

    atan2(2(wz + xy), w² + x² - y² - z²): the z-y-x Euler yaw, unchanged by the quaternion's
    scale, so an unnormalized quaternion gives the same yaw. The zero quaternion gives 0."""
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


def quaternion_from_yaw(yaw: float) -> Quaternion:
    """The unit quaternion (x, y, z, w) of a rotation by yaw about z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))
