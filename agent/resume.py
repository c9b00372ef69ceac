"""Where a simulated robot was: a record its agent rewrites every tick, read after a restart.

A real robot that loses its controller stops where it is; a simulated one should too, so a
restarted agent takes its plant's state from this record instead of the scenario's start. The
record is one fixed-size block written in place with pwrite (a few microseconds, no fsync: a
process killed with SIGKILL leaves the page cache intact) and carries a CRC, so a torn or
foreign file is ignored. It is valid only for the run (the epoch) that wrote it.
"""

from __future__ import annotations

import os
import struct
import zlib

MAGIC = b"DGVF"
_HEAD = struct.Struct("<4sHHdd")   # magic, version, number of values, epoch, t_sim
_CRC = struct.Struct("<I")
SIZE = 512


class StateFile:
    def __init__(self, path: str | os.PathLike, size: int):
        self.path = str(path)
        self.count = size
        self.body = struct.Struct(f"<{size}d")
        self.fd: int | None = None

    def read(self, epoch: float) -> tuple[float, tuple[float, ...]] | None:
        """(t_sim, values) of the last record written in this run, or None."""
        try:
            with open(self.path, "rb") as fh:
                raw = fh.read(SIZE)
        except OSError:
            return None
        n = _HEAD.size + self.body.size
        if len(raw) < n + _CRC.size or zlib.crc32(raw[:n]) != _CRC.unpack_from(raw, n)[0]:
            return None
        magic, version, count, rec_epoch, t = _HEAD.unpack_from(raw)
        if magic != MAGIC or version != 1 or count != self.count or rec_epoch != epoch:
            return None
        return t, self.body.unpack_from(raw, _HEAD.size)

    def write(self, epoch: float, t_sim: float, values: tuple[float, ...]) -> None:
        if self.fd is None:
            os.makedirs(os.path.dirname(self.path) or ".", exist_ok=True)
            self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        data = _HEAD.pack(MAGIC, 1, self.count, epoch, t_sim) + self.body.pack(*values)
        os.pwrite(self.fd, data + _CRC.pack(zlib.crc32(data)), 0)

    def close(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
