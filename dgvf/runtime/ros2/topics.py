"""One robot's command and pose topics in one wire format: what an agent and a plant use."""

from __future__ import annotations

from dgvf.runtime.ros2.attachment import AttachmentSequence
from dgvf.runtime.ros2.cdr import (
    decode_pose_stamped,
    decode_twist,
    decode_twist_stamped,
    encode_pose_stamped,
    encode_twist,
    encode_twist_stamped,
)
from dgvf.runtime.ros2.keys import fully_qualified_name, rmw_zenoh_key, ros2dds_key
from dgvf.runtime.ros2.types import (
    POSE_STAMPED,
    TWIST,
    TWIST_STAMPED,
    MessageType,
    PoseStamped,
    Time,
    Twist,
    quaternion_from_yaw,
)

FORMATS = ("rmw_zenoh", "ros2dds")


class Ros2Topics:
    """The command and pose topics of one robot, as keys and payloads of one wire format.

    format "rmw_zenoh": keys ``<domain>/<ns>/<topic>/<DDS type>/<RIHS01 hash>``, and every
    sample needs ``attachments()``'s attachment. format "ros2dds": keys ``<ns>/<topic>``, no
    attachment. namespace is the robot's ROS namespace (or the bridge's), without or with its
    leading '/'; a topic name starting with '/' ignores it. cmd_vel is a Twist unless
    cmd_vel_stamped (then a TwistStamped stamped with the time given and frame_id). type_hashes
    replaces the RIHS01 hash of a type by name (e.g. ``{"geometry_msgs/msg/Twist":
    TYPE_HASH_NOT_SUPPORTED}`` for Humble)."""

    def __init__(self, format: str = "rmw_zenoh", domain_id: int = 0, namespace: str = "",
                 cmd_vel_topic: str = "cmd_vel", pose_topic: str = "pose",
                 cmd_vel_stamped: bool = False, frame_id: str = "map",
                 type_hashes: dict[str, str] | None = None):
        if format not in FORMATS:
            raise ValueError(f"format must be one of {FORMATS}, got {format!r}")
        hashes = dict(type_hashes or {})
        known = {TWIST.name, TWIST_STAMPED.name, POSE_STAMPED.name}
        if not set(hashes) <= known:
            raise ValueError(f"type_hashes: unknown types {sorted(set(hashes) - known)}")
        if "\x00" in frame_id:
            raise ValueError(f"frame_id contains a NUL character: {frame_id!r}")
        if not isinstance(domain_id, int) or domain_id < 0:
            raise ValueError(f"domain_id must be a non-negative int, got {domain_id!r}")
        self.format = format
        self.domain_id = domain_id
        self.namespace = namespace.strip("/")
        self.cmd_vel_stamped = cmd_vel_stamped
        self.frame_id = frame_id
        self.cmd_vel_type = TWIST_STAMPED if cmd_vel_stamped else TWIST
        self.pose_type = POSE_STAMPED
        if self.cmd_vel_type.name in hashes:
            self.cmd_vel_type = self.cmd_vel_type._replace(type_hash=hashes[self.cmd_vel_type.name])
        if self.pose_type.name in hashes:
            self.pose_type = self.pose_type._replace(type_hash=hashes[self.pose_type.name])
        self.cmd_vel_topic = fully_qualified_name(cmd_vel_topic, namespace)
        self.pose_topic = fully_qualified_name(pose_topic, namespace)
        self.cmd_vel_key = self._key(self.cmd_vel_topic, self.cmd_vel_type)
        self.pose_key = self._key(self.pose_topic, self.pose_type)

    def _key(self, fq_topic: str, message_type: MessageType) -> str:
        if self.format == "rmw_zenoh":
            return rmw_zenoh_key(self.domain_id, fq_topic, message_type)
        return ros2dds_key(fq_topic)

    def __repr__(self) -> str:
        return (f"Ros2Topics(format={self.format!r}, cmd_vel_key={self.cmd_vel_key!r}, "
                f"pose_key={self.pose_key!r})")

    @property
    def needs_attachment(self) -> bool:
        return self.format == "rmw_zenoh"

    def attachments(self, gid: bytes | None = None) -> AttachmentSequence | None:
        """The attachment source of one publisher on these topics; None for ros2dds."""
        return AttachmentSequence(gid) if self.needs_attachment else None

    def encode_twist(self, v: float, omega: float, vz: float = 0.0, t: float = 0.0) -> bytes:
        """The cmd_vel payload of a planar robot: linear (v, 0, vz), angular (0, 0, omega); a
        TwistStamped stamped t seconds when cmd_vel_stamped."""
        linear, angular = (v, 0.0, vz), (0.0, 0.0, omega)
        if self.cmd_vel_stamped:
            return encode_twist_stamped(Time.from_seconds(t), self.frame_id, linear, angular)
        return encode_twist(linear, angular)

    def decode_twist(self, payload) -> Twist | None:
        """The Twist of a cmd_vel payload (of the stamped message when cmd_vel_stamped)."""
        if self.cmd_vel_stamped:
            stamped = decode_twist_stamped(payload)
            return None if stamped is None else stamped.twist
        return decode_twist(payload)

    def encode_pose_stamped(self, t: float, x: float, y: float, z: float, yaw: float) -> bytes:
        """The pose payload: position (x, y, z), the orientation of yaw about z, stamped t
        seconds, in frame_id."""
        return encode_pose_stamped(Time.from_seconds(t), self.frame_id, (x, y, z),
                                   quaternion_from_yaw(yaw))

    def decode_pose_stamped(self, payload) -> PoseStamped | None:
        """The pose payload decoded (``.stamp.to_seconds()``, ``.position``, ``.yaw``,
        ``.finite``), or None if it is not a PoseStamped."""
        return decode_pose_stamped(payload)
