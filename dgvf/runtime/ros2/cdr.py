"""CDR (XCDR1) encoding and decoding of the messages (the layouts are in the package's docstring).
Decoders return None for anything malformed and never raise; encoders raise ValueError for what
must not be sent."""

from __future__ import annotations

import math
import struct

from dgvf.runtime.ros2.types import (
    INT32_MAX,
    INT32_MIN,
    NANOSECONDS_PER_SECOND,
    PoseStamped,
    Quaternion,
    Time,
    Twist,
    TwistStamped,
    Vector3,
)

ENCAPSULATION_CDR_LE = b"\x00\x01\x00\x00"
_REPRESENTATION_BYTE_ORDER = {0x0000: ">", 0x0001: "<"}   # CDR_BE, CDR_LE
_HEADER_BYTES = 4
_MAX_PADDING = 3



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
# Decoding: None for anything malformed, never an exception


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
