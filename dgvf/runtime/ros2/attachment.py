"""The attachment rmw_zenoh puts on every sample (its layout is in the package's docstring)."""

from __future__ import annotations

import os
import struct
import time
from typing import NamedTuple

INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1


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
