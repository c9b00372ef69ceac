"""ROS 2 on the wire without ROS: CDR messages, the Zenoh keys of rmw_zenoh and
zenoh-bridge-ros2dds, and the attachment rmw_zenoh puts on every sample.

Pure Python on the standard library (struct, math, os, time), so a robot process can import it
without slowing its start. Nothing here talks to Zenoh: callers put and get the bytes.

Messages (docs/ros2.md has the same tables)
-------------------------------------------
Every payload is CDR (XCDR1 / "plain CDR", as rmw_zenoh's Fast-CDR and the bridge's CycloneDDS
write it): a 4-byte encapsulation header, then the message. The header is ``00 01 00 00``
(representation CDR_LE, options 0); encoders always write it, decoders also accept big-endian
``00 00 00 00`` and ignore the options. Every other representation (XCDR2, parameter lists) is
rejected. Alignment is relative to the first byte after the header: a value of n bytes starts
at a multiple of n (float64 at a multiple of 8). A string is a uint32 length that counts the
terminating NUL, the UTF-8 bytes, then the NUL. Offsets below are from the end of the header.

``geometry_msgs/msg/Twist`` (48 bytes, 52 with the header)::

    0   float64  linear.x      24  float64  angular.x
    8   float64  linear.y      32  float64  angular.y
    16  float64  linear.z      40  float64  angular.z

``std_msgs/msg/Header`` (starts every stamped message; frame_id of n UTF-8 bytes)::

    0   int32    stamp.sec
    4   uint32   stamp.nanosec         (< 10**9)
    8   uint32   L = n + 1             (length with the NUL)
    12  L bytes  frame_id, then NUL
        zero padding up to P = the next multiple of 8 after 12 + L

``geometry_msgs/msg/PoseStamped``: Header, then from P the Pose, 7 float64 (56 bytes)::

    P       position.x, P+8 position.y, P+16 position.z
    P+24    orientation.x, P+32 .y, P+40 .z, P+48 .w

``geometry_msgs/msg/TwistStamped``: Header, then from P the Twist above (48 bytes).

Decoders never raise: they return None for anything that is not such a message (wrong type,
truncated, unknown representation, a length past the end, a string of length 0 or not ending
in its NUL, with a NUL inside or not UTF-8, nanosec >= 10**9, more than 3 bytes after the
end). Up to 3 trailing bytes are allowed, because DDS pads serialized data to a multiple of 4.
Non-finite floats decode; the ``finite`` property of a decoded message says whether all of them
are finite, so a caller can reject it.
Encoders raise ValueError for values they cannot or must not send (NaN or infinite floats,
out-of-range integers, a NUL in a frame_id).

Keys
----
rmw_zenoh (rmw_zenoh's docs/design.md, "Topic and Service name mapping to Zenoh key
expressions"; liveliness_utils.cpp, ``TopicInfo``)::

    <domain_id>/<fully qualified topic name, no leading or trailing '/'>/<DDS type>/<type hash>
    0/robot3/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_9c45bf16fe...

The slashes of the topic name stay (only the liveliness tokens replace them by '%'). The type
hash is REP-2016's RIHS01, the same for Humble's successors Iron, Jazzy, Kilted and Rolling;
Humble has none (``TYPE_HASH_NOT_SUPPORTED``, not verified here).

zenoh-bridge-ros2dds (``ros2_name_to_key_expr`` in zenoh-plugin-ros2dds)::

    <bridge namespace without leading '/'>/<topic name without leading '/'>
    robot3/cmd_vel

The bridge carries the CDR bytes with their encapsulation header unchanged, with no attachment;
the domain id is the bridge's own DDS setting and is not in the key.

Attachment (rmw_zenoh only)
---------------------------
rmw_zenoh's ``AttachmentData::serialize_to_zbytes`` (attachment_helpers.cpp) writes with the
zenoh-ext serializer: int64 sequence_number, int64 source_timestamp, std::array<uint8_t, 16>
source_gid. The array goes as a sequence, so its length comes first as LEB128. 33 bytes::

    0   int64 LE  sequence number (rmw_zenoh's publishers count from 1)
    8   int64 LE  source timestamp, ns since the UNIX epoch
    16  uint8     0x10, the GID's length (LEB128 of 16)
    17  16 bytes  publisher GID

An rmw_zenoh subscription drops every sample without an attachment (``SubscriptionData::init``,
"Unable to obtain attachment"). It needs no liveliness token from the publisher to deliver a
sample: tokens only feed the ROS graph (``ros2 topic info``, matched counts).
"""

from __future__ import annotations

import math
import os
import struct
import time
from typing import NamedTuple

ENCAPSULATION_CDR_LE = b"\x00\x01\x00\x00"
_REPRESENTATION_BYTE_ORDER = {0x0000: ">", 0x0001: "<"}   # CDR_BE, CDR_LE
_HEADER_BYTES = 4
_MAX_PADDING = 3

INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1
INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1
NANOSECONDS_PER_SECOND = 10**9

Vector3 = tuple[float, float, float]
Quaternion = tuple[float, float, float, float]   # x, y, z, w


# ---------------------------------------------------------------------------------------------
# Types and their hashes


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


# ---------------------------------------------------------------------------------------------
# Decoded messages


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


# ---------------------------------------------------------------------------------------------
# CDR encoding


def _finite_floats(what: str, values) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if not all(map(math.isfinite, out)):
        raise ValueError(f"{what} is not finite: {out!r}")
    return out


def _vector(what: str, values, n: int) -> tuple[float, ...]:
    out = _finite_floats(what, values)
    if len(out) != n:
        raise ValueError(f"{what} needs {n} values, got {len(out)}")
    return out


def _encode_header(stamp: Time, frame_id: str) -> bytes:
    """The Header's bytes from body offset 0, padded with zeros to a multiple of 8."""
    sec, nanosec = stamp
    if not INT32_MIN <= sec <= INT32_MAX or not 0 <= nanosec < NANOSECONDS_PER_SECOND:
        raise ValueError(f"not a builtin_interfaces/Time: sec={sec!r}, nanosec={nanosec!r}")
    if "\x00" in frame_id:
        raise ValueError(f"frame_id contains a NUL character: {frame_id!r}")
    text = frame_id.encode("utf-8")
    out = struct.pack("<iII", sec, nanosec, len(text) + 1) + text + b"\x00"
    return out + b"\x00" * (-len(out) % 8)


def encode_twist(linear: Vector3, angular: Vector3) -> bytes:
    """A geometry_msgs/msg/Twist in CDR, with its header (52 bytes)."""
    values = _vector("linear", linear, 3) + _vector("angular", angular, 3)
    return ENCAPSULATION_CDR_LE + struct.pack("<6d", *values)


def encode_twist_stamped(stamp: Time, frame_id: str, linear: Vector3, angular: Vector3) -> bytes:
    """A geometry_msgs/msg/TwistStamped in CDR, with its header."""
    values = _vector("linear", linear, 3) + _vector("angular", angular, 3)
    return ENCAPSULATION_CDR_LE + _encode_header(stamp, frame_id) + struct.pack("<6d", *values)


def encode_pose_stamped(stamp: Time, frame_id: str, position: Vector3,
                        orientation: Quaternion) -> bytes:
    """A geometry_msgs/msg/PoseStamped in CDR, with its header. The orientation (x, y, z, w) is
    sent as given (ROS expects a unit quaternion)."""
    values = _vector("position", position, 3) + _vector("orientation", orientation, 4)
    return ENCAPSULATION_CDR_LE + _encode_header(stamp, frame_id) + struct.pack("<7d", *values)


# ---------------------------------------------------------------------------------------------
# CDR decoding: None for anything malformed, never an exception


class _Reader:
    """Reads one CDR payload; offsets are from the end of the encapsulation header."""

    __slots__ = ("data", "order", "size")

    def __init__(self, data: bytes, order: str):
        self.data = data
        self.order = order
        self.size = len(data) - _HEADER_BYTES

    def doubles(self, offset: int, n: int) -> tuple[float, ...] | None:
        if offset + 8 * n > self.size:
            return None
        return struct.unpack_from(f"{self.order}{n}d", self.data, _HEADER_BYTES + offset)

    def header(self) -> tuple[Time, str, int] | None:
        """The Header's stamp and frame_id and the offset where the next (float64) field starts."""
        if self.size < 12:
            return None
        sec, nanosec, length = struct.unpack_from(f"{self.order}iII", self.data, _HEADER_BYTES)
        if nanosec >= NANOSECONDS_PER_SECOND or not 1 <= length <= self.size - 12:
            return None
        start = _HEADER_BYTES + 12
        raw = self.data[start:start + length]
        if raw.find(0) != length - 1:     # exactly one NUL, the last byte
            return None
        try:
            frame_id = raw[:-1].decode("utf-8")
        except UnicodeDecodeError:
            return None
        end = 12 + length
        return Time(sec, nanosec), frame_id, end + (-end % 8)

    def ends_at(self, offset: int) -> bool:
        return 0 <= self.size - offset <= _MAX_PADDING


def _reader(payload) -> _Reader | None:
    if not isinstance(payload, (bytes, bytearray, memoryview)):
        return None
    data = bytes(payload)
    if len(data) < _HEADER_BYTES:
        return None
    order = _REPRESENTATION_BYTE_ORDER.get(int.from_bytes(data[:2], "big"))
    return None if order is None else _Reader(data, order)


def _twist_at(reader: _Reader, offset: int) -> Twist | None:
    values = reader.doubles(offset, 6)
    if values is None or not reader.ends_at(offset + 48):
        return None
    return Twist(values[0:3], values[3:6])


def decode_twist(payload) -> Twist | None:
    """A geometry_msgs/msg/Twist from CDR bytes, or None if they are not one."""
    reader = _reader(payload)
    return None if reader is None else _twist_at(reader, 0)


def decode_twist_stamped(payload) -> TwistStamped | None:
    """A geometry_msgs/msg/TwistStamped from CDR bytes, or None if they are not one."""
    reader = _reader(payload)
    header = None if reader is None else reader.header()
    if header is None:
        return None
    stamp, frame_id, offset = header
    twist = _twist_at(reader, offset)
    return None if twist is None else TwistStamped(stamp, frame_id, twist)


def decode_pose_stamped(payload) -> PoseStamped | None:
    """A geometry_msgs/msg/PoseStamped from CDR bytes, or None if they are not one."""
    reader = _reader(payload)
    header = None if reader is None else reader.header()
    if header is None:
        return None
    stamp, frame_id, offset = header
    values = reader.doubles(offset, 7)
    if values is None or not reader.ends_at(offset + 56):
        return None
    return PoseStamped(stamp, frame_id, values[0:3], values[3:7])


# ---------------------------------------------------------------------------------------------
# The rmw_zenoh attachment

GID_BYTES = 16                # RMW_GID_STORAGE_SIZE (rmw_zenoh design.md: "currently always 16")
ATTACHMENT_BYTES = 8 + 8 + 1 + GID_BYTES
_ATTACHMENT = struct.Struct("<qqB16s")


class Attachment(NamedTuple):
    """What an rmw_zenoh publisher attaches to each sample."""

    sequence_number: int
    source_timestamp_ns: int   # ns since the UNIX epoch
    source_gid: bytes          # 16 bytes


def encode_attachment(sequence_number: int, source_timestamp_ns: int, source_gid: bytes) -> bytes:
    """The 33-byte attachment of rmw_zenoh (layout in the module docstring)."""
    for what, value in (("sequence_number", sequence_number),
                        ("source_timestamp_ns", source_timestamp_ns)):
        if not isinstance(value, int) or not INT64_MIN <= value <= INT64_MAX:
            raise ValueError(f"{what} must be an int64, got {value!r}")
    if not isinstance(source_gid, (bytes, bytearray)) or len(source_gid) != GID_BYTES:
        raise ValueError(f"source_gid must be {GID_BYTES} bytes, got {source_gid!r}")
    return _ATTACHMENT.pack(sequence_number, source_timestamp_ns, GID_BYTES, bytes(source_gid))


def decode_attachment(raw) -> Attachment | None:
    """An rmw_zenoh attachment, or None if the bytes are not one. Like rmw_zenoh's own reader,
    it reads the three fields and ignores any bytes after them."""
    if not isinstance(raw, (bytes, bytearray, memoryview)) or len(raw) < ATTACHMENT_BYTES:
        return None
    sequence_number, timestamp, gid_length, gid = _ATTACHMENT.unpack_from(bytes(raw))
    if gid_length != GID_BYTES:
        return None
    return Attachment(sequence_number, timestamp, gid)


class AttachmentSequence:
    """The attachments of one publisher: its GID, sequence numbers from 1, the time of sending.

    An rmw_zenoh subscription counts a jump in a publisher's sequence numbers as lost messages
    and reports the GID as the message's publisher; any 16 bytes that stay the same for the
    publisher will do (rmw_zenoh's own are a hash of its liveliness token). A random GID is
    drawn when none is given."""

    def __init__(self, gid: bytes | None = None):
        self.gid = os.urandom(GID_BYTES) if gid is None else bytes(gid)
        if len(self.gid) != GID_BYTES:
            raise ValueError(f"a GID is {GID_BYTES} bytes, got {len(self.gid)}")
        self.sequence_number = 0    # of the last attachment made

    def next(self, timestamp_ns: int | None = None) -> bytes:
        """The attachment of the next sample (timestamp: now, unless given)."""
        self.sequence_number += 1
        stamp = time.time_ns() if timestamp_ns is None else timestamp_ns
        return encode_attachment(self.sequence_number, stamp, self.gid)


# ---------------------------------------------------------------------------------------------
# Names and keys


def _check_name_tokens(what: str, name: str) -> None:
    """ROS 2 names: tokens of [A-Za-z0-9_], not starting with a digit, separated by single '/'."""
    for token in name.strip("/").split("/"):
        if (not token or token[0].isdigit()
                or not all(c == "_" or (c.isascii() and c.isalnum()) for c in token)):
            raise ValueError(f"not a valid ROS 2 {what}: {name!r}")


def fully_qualified_name(topic: str, namespace: str = "") -> str:
    """The topic's fully qualified ROS 2 name: a relative name goes under the namespace, an
    absolute one ('/...') stays as it is. ``("cmd_vel", "robot3") -> "/robot3/cmd_vel"``."""
    if topic.startswith("~"):
        raise ValueError(f"private topic names (~) are not supported: {topic!r}")
    if not topic or topic.endswith("/") or "//" in topic:
        raise ValueError(f"not a valid ROS 2 topic name: {topic!r}")
    _check_name_tokens("topic name", topic)
    if topic.startswith("/"):
        return topic
    ns = namespace.strip("/")
    if ns:
        if "//" in ns:
            raise ValueError(f"not a valid ROS 2 namespace: {namespace!r}")
        _check_name_tokens("namespace", ns)
        return f"/{ns}/{topic}"
    return f"/{topic}"


def rmw_zenoh_key(domain_id: int, fq_topic: str, message_type: MessageType) -> str:
    """rmw_zenoh's data key of a topic (fully qualified name) on a domain."""
    if not isinstance(domain_id, int) or domain_id < 0:
        raise ValueError(f"domain_id must be a non-negative int, got {domain_id!r}")
    return f"{domain_id}/{fq_topic.strip('/')}/{message_type.dds_name}/{message_type.type_hash}"


def ros2dds_key(fq_topic: str) -> str:
    """zenoh-bridge-ros2dds's key of a topic (fully qualified name, with the bridge's namespace
    when it has one): the name without its leading '/'."""
    return fq_topic.lstrip("/")


# Liveliness tokens (rmw_zenoh's design.md, "Graph Cache"; liveliness_utils.cpp, ``Entity``).
# Not needed for data to flow; they make an endpoint visible to `ros2 node list`/`topic info`.

_RELIABILITY = {"reliable": 1, "best_effort": 2}          # rmw/types.h
_DURABILITY = {"transient_local": 1, "volatile": 2}
_DEFAULT_RELIABILITY, _DEFAULT_DURABILITY, _DEFAULT_DEPTH = 1, 2, 42   # rmw_zenoh's qos.cpp


def _mangle(name: str) -> str:
    return name.replace("/", "%")


def qos_keyexpr(reliability: str = "reliable", durability: str = "volatile",
                depth: int = 10) -> str:
    """rmw_zenoh's ``qos_to_keyexpr`` for a KEEP_LAST history of this depth, with its default
    deadline, lifespan and liveliness. A field equal to rmw_zenoh's default (reliable, volatile,
    keep_last, depth 42, infinite durations, automatic liveliness) is left empty:
    ``"::,10:,:,:,,"`` is reliable, volatile, keep_last 10."""
    if reliability not in _RELIABILITY or durability not in _DURABILITY:
        raise ValueError(f"unknown QoS: reliability {reliability!r}, durability {durability!r}")
    if not isinstance(depth, int) or depth < 1:
        raise ValueError(f"depth must be a positive int, got {depth!r}")
    rel = _RELIABILITY[reliability]
    dur = _DURABILITY[durability]
    parts = ("" if rel == _DEFAULT_RELIABILITY else str(rel),
             "" if dur == _DEFAULT_DURABILITY else str(dur),
             "," + ("" if depth == _DEFAULT_DEPTH else str(depth)),
             ",", ",", ",,")
    return ":".join(parts)


def _token_prefix(domain_id: int, zid: str, node_id: int, entity_id: int, kind: str,
                  enclave: str, namespace: str, node_name: str) -> str:
    ns = "/" + namespace.strip("/")
    return (f"@ros2_lv/{domain_id}/{zid}/{node_id}/{entity_id}/{kind}/"
            f"{_mangle(enclave)}/{_mangle(ns)}/{_mangle(node_name)}")


def rmw_zenoh_node_token(domain_id: int, zid: str, node_id: int, namespace: str, node_name: str,
                         enclave: str = "/") -> str:
    """The liveliness token of a node:
    ``@ros2_lv/<domain>/<zid>/<node_id>/<node_id>/NN/<enclave>/<namespace>/<node name>``, names
    mangled ('/' -> '%', so the root namespace and enclave are '%'). zid is the Zenoh session
    id as text (``str(session.info.zid())``)."""
    return _token_prefix(domain_id, zid, node_id, node_id, "NN", enclave, namespace, node_name)


def rmw_zenoh_endpoint_token(kind: str, domain_id: int, zid: str, node_id: int, entity_id: int,
                             namespace: str, node_name: str, fq_topic: str,
                             message_type: MessageType, qos: str, enclave: str = "/") -> str:
    """The liveliness token of a publisher (kind "MP") or subscription ("MS"):
    ``@ros2_lv/<domain>/<zid>/<node_id>/<entity_id>/<kind>/<enclave>/<namespace>/<node name>/
    <topic>/<DDS type>/<type hash>/<qos>``, names mangled; qos from ``qos_keyexpr``."""
    if kind not in ("MP", "MS"):
        raise ValueError(f"kind must be 'MP' (publisher) or 'MS' (subscription), got {kind!r}")
    prefix = _token_prefix(domain_id, zid, node_id, entity_id, kind, enclave, namespace, node_name)
    return (f"{prefix}/{_mangle(fq_topic)}/{_mangle(message_type.dds_name)}/"
            f"{_mangle(message_type.type_hash)}/{qos}")


# ---------------------------------------------------------------------------------------------
# The API of an agent and a plant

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
