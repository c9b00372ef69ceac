"""The form of a message: size, version, types, finiteness, lengths, counters and that the sender
matches its key. ``Validator`` returns None for a bad message and counts why; it never raises into
a control loop. Whether the values are believable is dgvf.runtime.admission's job."""

from __future__ import annotations

import math
from collections import Counter

import msgspec

from dgvf.runtime import signing
from dgvf.runtime.protocol.histograms import AGE_BINS, LATENCY_EDGES_MS
from dgvf.runtime.protocol.messages import (
    MAX_COORD_BYTES,
    MAX_COORDINATES,
    MAX_EPOCH_BYTES,
    MAX_EVENT_BYTES,
    MAX_POSE_BYTES,
    MAX_RECONFIG_BYTES,
    MAX_SENSED,
    MAX_TELEMETRY_BYTES,
    VERSION,
    Command,
    Coord,
    Event,
    FleetConfig,
    Leader,
    PlantStatus,
    Pose,
    Reconfigure,
    RobotPose,
    Sensed,
    State,
    Stats,
    event_body,
    overrides_problem,
)

_coord_decoder = msgspec.msgpack.Decoder(Coord)
_pose_decoder = msgspec.msgpack.Decoder(Pose)
_state_decoder = msgspec.msgpack.Decoder(State)
_stats_decoder = msgspec.msgpack.Decoder(Stats)
_event_decoder = msgspec.msgpack.Decoder(Event)
_leader_decoder = msgspec.msgpack.Decoder(Leader)
_robot_pose_decoder = msgspec.msgpack.Decoder(RobotPose)
_command_decoder = msgspec.msgpack.Decoder(Command)
_sensed_decoder = msgspec.msgpack.Decoder(Sensed)
_plant_status_decoder = msgspec.msgpack.Decoder(PlantStatus)
_reconfigure_decoder = msgspec.msgpack.Decoder(Reconfigure)
_fleet_config_decoder = msgspec.msgpack.Decoder(FleetConfig)


def _finite(*values: float) -> bool:
    return all(map(math.isfinite, values))


_U32 = 1 << 32


def _counters(incarnation: int, *counts: int) -> bool:
    """An incarnation is a 32-bit number; counts (sequence numbers, ticks, messages) are not negative."""
    return 0 <= incarnation < _U32 and min(counts, default=0) >= 0


class Validator:
    """Decodes and checks the form of messages; counts every rejection by reason (``rejected``)."""

    def __init__(self):
        self.rejected: Counter[str] = Counter()
        self.last = ""  # the reason of the last rejection

    def reject(self, reason: str):
        self.rejected[reason] += 1
        self.last = reason
        return None

    def _decode(self, decoder, payload: bytes, limit: int):
        if len(payload) > limit:
            return self.reject("too large")
        try:
            msg = decoder.decode(payload)
        except (msgspec.DecodeError, msgspec.ValidationError):
            return self.reject("malformed")
        if msg.v != VERSION:
            return self.reject("version")
        return msg

    def _checked(self, msg, sender_ok: bool, length_ok: bool, counters_ok: bool, values):
        """The checks most decoders share, in this order (the first that fails is the reason):
        the sender is the key's, the lengths are right, the counters are in range, every float
        is finite."""
        if not sender_ok:
            return self.reject("sender does not match key")
        if not length_ok:
            return self.reject("wrong length")
        if not counters_ok:
            return self.reject("bad counter")
        if not _finite(*values):
            return self.reject("not finite")
        return msg

    def coord(self, payload: bytes, sender: int, m: int) -> Coord | None:
        """A coordination message from the agent whose key carried ``sender``, or None."""
        msg = self._decode(_coord_decoder, payload, MAX_COORD_BYTES)
        return msg and self._checked(msg, msg.id == sender, len(msg.w) == m, _counters(msg.inc, msg.seq),
                                     (msg.t_sim, msg.t_wall, *msg.w))

    def pose(self, payload: bytes, n: int) -> Pose | None:
        msg = self._decode(_pose_decoder, payload, MAX_POSE_BYTES)
        return msg and self._checked(msg, True, len(msg.p) == n, _counters(msg.inc, msg.seq),
                                     (msg.t_sim, msg.t_wall, *msg.p))

    def state(self, payload: bytes, sender: int | None, n: int, m: int) -> State | None:
        msg = self._decode(_state_decoder, payload, MAX_TELEMETRY_BYTES)
        return msg and self._checked(msg, sender is not None and msg.id == sender,
                                     len(msg.x) == n and len(msg.w) == m and len(msg.dw) == m,
                                     _counters(msg.inc, msg.tick, msg.formation),
                                     (msg.t_sim, msg.t_wall, msg.theta, *msg.w, *msg.dw, *msg.x))

    def stats(self, payload: bytes, sender: int | None) -> Stats | None:
        msg = self._decode(_stats_decoder, payload, MAX_TELEMETRY_BYTES)
        if msg is None:
            return None
        if sender is None or msg.id != sender:
            return self.reject("sender does not match key")
        if not _finite(msg.t_sim, msg.t_wall):
            return self.reject("not finite")
        counters = [msg.ticks, msg.late_ticks, msg.skipped_ticks, msg.sent, msg.guard_events, msg.filtered,
                    msg.sidesteps, *msg.rejected.values()]
        if len(msg.rejected) > 32 or any(len(r) > 40 for r in msg.rejected):
            return self.reject("malformed")
        lat_bins = len(LATENCY_EDGES_MS) - 1
        for link in msg.links:
            if len(link.latency) != lat_bins or len(link.age) != AGE_BINS:
                return self.reject("wrong length")
            counters += [link.received, link.lost, link.rejected, link.dropped_by_faults, link.duplicated,
                         link.stale, *link.latency, *link.age]
        if not _counters(msg.inc, *counters):
            return self.reject("bad counter")
        return msg

    def leader(self, payload: bytes) -> Leader | None:
        msg = self._decode(_leader_decoder, payload, MAX_COORD_BYTES)
        return msg and self._checked(msg, True, len(msg.w) == 1, _counters(msg.inc, msg.seq),
                                     (msg.t_sim, msg.t_wall, *msg.w))

    def robot_pose(self, payload: bytes, sender: int, n: int) -> RobotPose | None:
        msg = self._decode(_robot_pose_decoder, payload, MAX_POSE_BYTES)
        return msg and self._checked(msg, msg.id == sender, len(msg.p) == n, _counters(msg.inc, msg.seq),
                                     (msg.t_sim, msg.t_wall, msg.theta, *msg.p))

    def command(self, payload: bytes, sender: int, size: int) -> Command | None:
        msg = self._decode(_command_decoder, payload, MAX_COORD_BYTES)
        return msg and self._checked(msg, msg.id == sender, len(msg.u) == size, _counters(msg.inc, msg.seq),
                                     (msg.t_sim, msg.t_wall, *msg.u))

    def sensed(self, payload: bytes, sender: int, n: int) -> Sensed | None:
        msg = self._decode(_sensed_decoder, payload, MAX_TELEMETRY_BYTES)
        return msg and self._checked(
            msg, msg.id == sender,
            len(msg.others) <= MAX_SENSED and all(len(o) in (n + 1, 2 * n + 2) for o in msg.others)
            and len(msg.own) in (0, n + 2),
            msg.seq >= 0, (msg.t_sim, msg.t_wall, *msg.own, *(c for o in msg.others for c in o)))

    def plant_status(self, payload: bytes, robots: int) -> PlantStatus | None:
        msg = self._decode(_plant_status_decoder, payload, MAX_TELEMETRY_BYTES)
        if msg is None:
            return None
        pairs_ok = all(len(c) == 3 and 0 <= c[0] < c[1] < robots for c in msg.collisions)
        counts = [msg.seq, msg.behind, msg.missed, msg.resets, *(c[2] for c in msg.collisions)]
        return self._checked(msg, True, pairs_ok, _counters(msg.inc, *counts) and msg.contact_time >= 0,
                             (msg.t_sim, msg.t_wall, msg.real_time_factor, msg.closest, msg.closest_t,
                              msg.contact_time))

    def event(self, payload: bytes) -> Event | None:
        msg = self._decode(_event_decoder, payload, MAX_EVENT_BYTES)
        if msg is None:
            return None
        if not _finite(msg.t_sim, msg.t_wall):
            return self.reject("not finite")
        return msg

    def _overrides(self, items: list[str]) -> bool:
        return overrides_problem(items) is None

    def reconfigure(self, payload: bytes) -> Reconfigure | None:
        """A reconfiguration's form; whether the overrides make a scenario the fleet can run, and
        whether it comes in time, is the receiver's (dgvf.runtime.reconfig)."""
        msg = self._decode(_reconfigure_decoder, payload, MAX_RECONFIG_BYTES)
        if msg is None:
            return None
        if msg.seq < 1:
            return self.reject("bad counter")
        if not _finite(msg.t_apply, msg.t_wall):
            return self.reject("not finite")
        if msg.t_apply < 0:
            return self.reject("out of range")
        if not self._overrides(msg.overrides):
            return self.reject("malformed")
        return msg

    def fleet_config(self, payload: bytes) -> FleetConfig | None:
        msg = self._decode(_fleet_config_decoder, payload, 2 * MAX_RECONFIG_BYTES)
        if msg is None:
            return None
        if msg.seq < 0:
            return self.reject("bad counter")
        if not _finite(msg.t_apply, msg.epoch, msg.time_scale, *msg.phase) or not msg.time_scale > 0:
            return self.reject("not finite")
        if len(msg.phase) > MAX_COORDINATES:
            return self.reject("wrong length")
        if not (self._overrides(msg.base) and self._overrides(msg.overrides)):
            return self.reject("malformed")
        return msg

    def epoch(self, payload: bytes, key: bytes | None = None, swarm: str = "") -> float | None:
        """The launcher's start signal: the epoch as text (UNIX seconds), then its tag in hex.
        With this run's key (dgvf.runtime.signing) only a reply tagged under it is believed."""
        if len(payload) > MAX_EPOCH_BYTES:
            return self.reject("too large")
        text, _, mac = payload.partition(b" ")
        try:
            value = float(text.decode("ascii"))
            mac = bytes.fromhex(mac.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            return self.reject("malformed")
        if not math.isfinite(value):
            return self.reject("not finite")
        if key is not None and not signing.valid(key, "epoch", swarm, text, mac):
            return self.reject("not from the launcher")
        return value

    def event_from(self, payload: bytes, key: bytes | None, swarm: str) -> Event | None:
        """``event``, and with this run's key only one the launcher tagged."""
        msg = self.event(payload)
        if msg is not None and key is not None and not signing.valid(key, "event", swarm, event_body(msg), msg.mac):
            return self.reject("not from the launcher")
        return msg
