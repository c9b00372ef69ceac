"""An agent's input log: which messages it took off the network at each tick, for a replay.

What an agent does at tick k depends on what had reached its rings by then, which only the
agent can know (a recorder hears the same messages at other times). So a recorded run's agents
name every message they take, tick by tick (source, incarnation, sequence number: 12 bytes,
not the message), and send the log as ``Inputs`` about once a simulated second. `dgvf replay
--robot I` (dgvf/runtime/replay.py) looks the messages up in the recording and gives them to
the agent again at the same ticks and wall times.
"""

from __future__ import annotations

import msgspec

from dgvf.runtime import protocol as P

MAX_NAMES = 2000   # messages named in one Inputs (at most 16 bytes each: 32 kB of MAX_TELEMETRY_BYTES)


class _IdHead(msgspec.Struct, array_like=True):   # Coord, RobotPose: [v, id, inc, seq, ...]
    v: int
    id: int
    inc: int
    seq: int


class _Head(msgspec.Struct, array_like=True):     # Pose, Leader: [v, inc, seq, ...]
    v: int
    inc: int
    seq: int


class _SensedHead(msgspec.Struct, array_like=True):  # Sensed: [v, id, seq, ...] (no incarnation)
    v: int
    id: int
    seq: int


class _SeqHead(msgspec.Struct, array_like=True):  # Reconfigure: [v, seq, ...]
    v: int
    seq: int


_HEADS = {P.INPUT_LEADER: _Head, P.INPUT_TARGET: _Head, P.INPUT_ROBOT_POSE: _IdHead,
          P.INPUT_SENSED: _SensedHead, P.INPUT_COMMAND: _SeqHead}


def name_of(source: int, payload: bytes) -> tuple[int, int]:
    """(inc, seq) of a message from ``source``; (-1, -1) if it cannot be read."""
    try:
        head = msgspec.msgpack.decode(payload, type=_HEADS.get(source, _IdHead))
    except (msgspec.DecodeError, msgspec.ValidationError):
        return -1, -1
    return getattr(head, "inc", 0), head.seq


class LoggedRing:
    """A ring whose takes are written into the log."""

    def __init__(self, ring, source: int, log: InputLog):
        self.ring, self.source, self.log = ring, source, log

    def payloads(self) -> list[bytes]:
        out = self.ring.payloads()
        took, source = self.log.took, self.source
        for payload in out:
            took.append([source, *name_of(source, payload)])
        return out

    def undeclare(self) -> None:
        self.ring.undeclare()


class InputLog:
    def __init__(self, i: int, inc: int):
        self.i, self.inc = i, inc
        self.seq = 0   # Inputs messages sent (a replay tells a lost one from a skipped tick)
        self.ticks: list[P.TickInputs] = []
        self.took: list[list[int]] = []
        self.names = 0   # messages named since the last payload

    def wrap(self, ring, source: int) -> LoggedRing:
        return LoggedRing(ring, source, self)

    @property
    def full(self) -> bool:
        """Time to send, whatever the tick: the message stays well under its size limit."""
        return self.names + len(self.took) + len(self.ticks) > MAX_NAMES

    def begin(self, k: int, now: float) -> None:
        """A tick starts: what the rings give from now on is this tick's."""
        self.names += len(self.took)
        self.took = []
        self.ticks.append(P.TickInputs(k, now, self.took))

    def payload(self) -> bytes | None:
        """The ticks since the last call, as an Inputs message (None: none)."""
        if not self.ticks:
            return None
        msg = P.Inputs(P.VERSION, self.i, self.inc, self.seq, self.ticks)
        self.seq += 1
        self.ticks, self.took, self.names = [], [], 0   # called at a tick's end: the next begins afresh
        return P.encode(msg)
