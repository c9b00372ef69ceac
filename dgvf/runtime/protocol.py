"""What crosses the network: Zenoh keys, msgpack messages, and their structural validation.

Between agents only ``Coord`` travels: the sender's virtual coordinates w = (w1, ..., w_m), its
id, its incarnation and sequence number, and two times (about 50 bytes). Everything else
(``State``, ``Stats``) is telemetry for the monitor and never feeds back into control; ``Pose``
is the target's position, ``Event`` the launcher's record of an injected fault, ``Reconfigure``
a live change of the formation (the commander's) and ``FleetConfig`` the latest one (the
launcher's answer to a query, for processes that start later).

Messages are msgpack arrays (msgspec structs with ``array_like``), versioned by their first
element. ``Validator`` checks what a message is: size, version, types, finiteness, lengths and
that the sender matches its key. Whether its values are believable (times, ranges, what the
sender could have reached) is dgvf.runtime.admission's job. Both return None for a bad message
and count why; neither raises into a control loop.

Incarnation: a random 32-bit number a process draws when it starts. Sequence numbers count the
messages of one incarnation from 0, so a restarted sender is told apart from a replay of its
old messages, and gaps are losses.
"""

from __future__ import annotations

import math
import os
from collections import Counter
from dataclasses import dataclass

import msgspec

VERSION = 2
MAX_COORD_BYTES = 96
MAX_POSE_BYTES = 96
MAX_EVENT_BYTES = 1024
MAX_TELEMETRY_BYTES = 65536
MAX_EPOCH_BYTES = 64
MAX_RECONFIG_BYTES = 8192
MAX_OVERRIDES = 64        # overrides a reconfiguration may carry
MAX_OVERRIDE_CHARS = 1024
MAX_COORDINATES = 8       # virtual coordinates per robot a receiver decodes at most


def new_incarnation() -> int:
    """A random 32-bit number for this process's life (os.urandom: the secrets module would
    load OpenSSL into every robot process)."""
    return int.from_bytes(os.urandom(4), "little")


@dataclass(frozen=True)
class Keys:
    """Key expressions of one swarm (docs/runtime.md, "Messages")."""

    swarm: str

    def coord(self, i: int) -> str:
        return f"dgvf/{self.swarm}/agent/{i}/coord"

    def state(self, i: int | str) -> str:
        return f"dgvf/{self.swarm}/agent/{i}/state"

    def stats(self, i: int | str) -> str:
        return f"dgvf/{self.swarm}/agent/{i}/stats"

    def pose(self, name: str) -> str:
        return f"dgvf/{self.swarm}/target/{name}/pose"

    def alive(self, kind: str, name: int | str) -> str:
        return f"dgvf/{self.swarm}/alive/{kind}/{name}"

    @property
    def alive_all(self) -> str:
        return f"dgvf/{self.swarm}/alive/**"

    @property
    def epoch(self) -> str:
        return f"dgvf/{self.swarm}/epoch"

    @property
    def events(self) -> str:
        return f"dgvf/{self.swarm}/events"

    @property
    def command(self) -> str:
        return f"dgvf/{self.swarm}/command"

    @property
    def config(self) -> str:
        """The latest reconfiguration: a query the launcher answers."""
        return f"dgvf/{self.swarm}/config"

    def leader(self, name: str) -> str:
        return f"dgvf/{self.swarm}/target/{name}/leader"

    def robot_pose(self, i: int | str) -> str:
        return f"dgvf/{self.swarm}/robot/{i}/pose"

    def robot_cmd(self, i: int | str) -> str:
        return f"dgvf/{self.swarm}/robot/{i}/cmd"

    def robot_sensed(self, i: int | str) -> str:
        return f"dgvf/{self.swarm}/robot/{i}/sensed"

    @staticmethod
    def agent_id(key: str) -> int | None:
        """The id in ``dgvf/<swarm>/agent/<id>/...`` or ``.../alive/agent/<id>``, else None."""
        parts = str(key).split("/")
        for j, part in enumerate(parts[:-1]):
            if part == "agent" and parts[j + 1].isdigit():
                return int(parts[j + 1])
        return None


class Coord(msgspec.Struct, array_like=True, frozen=True):
    """An agent's virtual coordinates at sim time t_sim: the only control message."""

    v: int
    id: int
    inc: int          # the sender's incarnation
    seq: int          # messages sent by this incarnation, from 0
    t_sim: float      # s, simulated time of w
    t_wall: float     # s, UNIX time when sent
    w: list[float]    # (w1, ..., w_m)


class Pose(msgspec.Struct, array_like=True, frozen=True):
    """The target's measured position."""

    v: int
    inc: int
    seq: int
    t_sim: float
    t_wall: float
    p: list[float]    # position, 2 or 3 components


class State(msgspec.Struct, array_like=True, frozen=True):
    """Telemetry: an agent's state at a tick of the shared grid (so the monitor can align samples)."""

    v: int
    id: int
    inc: int
    tick: int
    t_sim: float
    t_wall: float
    x: list[float]
    theta: float
    w: list[float]
    dw: list[float]   # w' (for the speed error)
    neighbours: int   # neighbours in the consensus sum now
    substeps: int     # integrator steps in the last tick
    holding: bool     # the loop guard holds the last good state (a failed or out-of-bounds step)
    stopped: bool     # external plant: no fresh pose, the robot is told to stop
    formation: int = 0  # the sequence number of the reconfiguration it runs (0: the scenario's)


class LinkStats(msgspec.Struct, array_like=True, frozen=True):
    """Counters of the link into an agent from one neighbour, cumulative since the agent started."""

    sender: int
    received: int             # arrived from the network and decoded
    lost: int                 # missing sequence numbers among arrivals
    rejected: int             # malformed or not believable (counted by reason in Stats)
    dropped_by_faults: int    # discarded by the injected loss model or a scheduled cut
    duplicated: int           # extra copies injected
    stale: int                # arrived older than the value already held (reordering)
    latency: list[int]        # histogram (LATENCY_EDGES_MS) of arrival-at-use minus send time
    age: list[int]            # counts of the information age at each tick, in periods (AGE_BINS)


class Stats(msgspec.Struct, array_like=True, frozen=True):
    v: int
    id: int
    inc: int
    t_sim: float
    t_wall: float
    ticks: int
    late_ticks: int           # ticks that started more than half a period after their deadline
    skipped_ticks: int        # deadlines missed entirely
    sent: int
    guard_events: int         # steps the loop guard refused (state held)
    filtered: int             # ticks the safety filter changed the command (external plant)
    sidesteps: int            # ... of which it broke a deadlock
    rejected: dict[str, int]  # every input this agent dropped, by reason
    links: list[LinkStats]


class Leader(msgspec.Struct, array_like=True, frozen=True):
    """A pinned target's own path parameter w1_L(t), on ``target/<name>/leader``: the virtual
    leader of the w1 consensus for the robots that hear it."""

    v: int
    inc: int
    seq: int
    t_sim: float
    t_wall: float
    w: list[float]    # [w1_L]


class RobotPose(msgspec.Struct, array_like=True, frozen=True):
    """A robot's measured pose (motion capture or odometry), on ``robot/<id>/pose``."""

    v: int
    id: int
    inc: int
    seq: int
    t_sim: float
    t_wall: float
    p: list[float]    # position, 2 or 3 components
    theta: float      # heading (rad)


class Command(msgspec.Struct, array_like=True, frozen=True):
    """What an agent tells its robot to do, on ``robot/<id>/cmd``: a unicycle's (v, omega[, z'])
    or a single integrator's velocity."""

    v: int
    id: int
    inc: int
    seq: int
    t_sim: float
    t_wall: float
    u: list[float]


class Sensed(msgspec.Struct, array_like=True, frozen=True):
    """What a robot's sensor sees, on ``robot/<id>/sensed``: the other robots within range, each as
    its position relative to this robot and its heading, and where the sensor measures it, its
    velocity in the world frame and its turn rate ([dx, dy(, dz), theta(, vx, vy(, vz), omega)]).
    ``own`` is this robot's own heading, velocity and turn rate as the same sensor measured them
    ([theta, vx, vy(, vz), omega]; empty without velocities): the safety filter uses velocities
    only when both robots of a pair take them from one source."""

    v: int
    id: int
    seq: int
    t_sim: float
    t_wall: float
    others: list[list[float]]
    own: list[float] = []


class Event(msgspec.Struct, array_like=True, frozen=True):
    """A fault the launcher injected, or healed (the monitor records it)."""

    v: int
    t_sim: float
    t_wall: float
    index: int                # the entry of faults.schedule (-1: not scheduled, e.g. a restart)
    kind: str                 # partition, kill, ..., or "restart"
    phase: str                # "start" or "heal"
    robots: list[int]
    text: str


class Reconfigure(msgspec.Struct, array_like=True, frozen=True):
    """A live change of the formation, on ``command``: every process applies the scenario with
    these overrides (the `--set` syntax, every live one since the start) from the first tick at
    or after t_apply."""

    v: int
    seq: int              # the fleet's reconfigurations, from 1; a process applies only newer ones
    t_apply: float        # s, simulated
    t_wall: float         # s, UNIX time when sent
    overrides: list[str]


class FleetConfig(msgspec.Struct, array_like=True, frozen=True):
    """The launcher's answer on ``config``: the latest reconfiguration it accepted (seq 0: none),
    the run's own overrides, and its clock, so a commander and a late process agree with the fleet."""

    v: int
    seq: int
    t_apply: float
    epoch: float          # UNIX time of t = 0 (0: not started)
    time_scale: float
    base: list[str]       # `dgvf run --set ...`: every process runs with these
    overrides: list[str]  # the latest reconfiguration's
    # phase_k after it: w_k's nominal value is w_k*' t + w*_k + phase_k, and every speed change
    # so far moved it (dgvf.core.scenario.live.phase): a process starting later cannot work it out
    # from the latest overrides alone
    phase: list[float] = []


# Log-spaced histogram bins for latencies: 0.01 ms to 10 s, 10 bins per decade.
LATENCY_EDGES_MS = tuple(0.01 * 10 ** (k / 10) for k in range(61))


def latency_bin(ms: float) -> int:
    if not ms > LATENCY_EDGES_MS[0]:   # also nan
        return 0
    if ms >= LATENCY_EDGES_MS[-1]:
        return len(LATENCY_EDGES_MS) - 2
    k = int(10 * math.log10(ms / 0.01))
    return min(k, len(LATENCY_EDGES_MS) - 2)


def histogram_quantile(counts: list[int], q: float) -> float | None:
    """Quantile q (0..1) of a histogram over LATENCY_EDGES_MS, interpolated in its bin (ms)."""
    total = sum(counts)
    if total == 0:
        return None
    target = q * total
    acc = 0
    for k, c in enumerate(counts):
        if acc + c >= target and c > 0:
            lo, hi = LATENCY_EDGES_MS[k], LATENCY_EDGES_MS[k + 1]
            frac = (target - acc) / c
            return lo * (hi / lo) ** frac  # geometric inside a log bin
        acc += c
    return LATENCY_EDGES_MS[-1]


def empty_histogram() -> list[int]:
    return [0] * (len(LATENCY_EDGES_MS) - 1)


# Information age counts whole periods: every agent's tick k is at simulated time k T (on the
# shared grid or staggered), so the value used at a tick is exactly a whole number of periods
# old (log bins would blur 80 ms into 79-100 ms).
AGE_BINS = 64  # 0, 1, ..., 63 periods; the last bin holds 63 or more


def age_bin(periods: float) -> int:
    return min(max(0, round(periods)), AGE_BINS - 1)


def empty_age_histogram() -> list[int]:
    return [0] * AGE_BINS


def age_quantile(counts: list[int], q: float, period_ms: float) -> float | None:
    """Quantile q (0..1) of an age histogram, in ms: the smallest age with that share at or below it."""
    total = sum(counts)
    if total == 0:
        return None
    acc = 0
    for k, c in enumerate(counts):
        acc += c
        if acc >= q * total:
            return k * period_ms
    return (AGE_BINS - 1) * period_ms


_encoder = msgspec.msgpack.Encoder()
_coord_decoder = msgspec.msgpack.Decoder(Coord)
_pose_decoder = msgspec.msgpack.Decoder(Pose)
_state_decoder = msgspec.msgpack.Decoder(State)
_stats_decoder = msgspec.msgpack.Decoder(Stats)
_event_decoder = msgspec.msgpack.Decoder(Event)
_leader_decoder = msgspec.msgpack.Decoder(Leader)
_robot_pose_decoder = msgspec.msgpack.Decoder(RobotPose)
_command_decoder = msgspec.msgpack.Decoder(Command)
_sensed_decoder = msgspec.msgpack.Decoder(Sensed)
_reconfigure_decoder = msgspec.msgpack.Decoder(Reconfigure)
_fleet_config_decoder = msgspec.msgpack.Decoder(FleetConfig)
MAX_SENSED = 64          # robots a sensed message may list


def encode(msg) -> bytes:
    return _encoder.encode(msg)


def _finite(*values: float) -> bool:
    return all(map(math.isfinite, values))


_U32 = 1 << 32


def overrides_problem(items: list[str]) -> str | None:
    """Why these `--set` overrides cannot travel in a reconfiguration or a fleet's config, or None."""
    if len(items) > MAX_OVERRIDES:
        return f"{len(items)} overrides, more than the {MAX_OVERRIDES} a message carries"
    for o in items:
        if not (0 < len(o) <= MAX_OVERRIDE_CHARS and "=" in o and o.isprintable()):
            return (f"{o[:40]!r}...: an override is KEY=VALUE on one line of at most {MAX_OVERRIDE_CHARS} "
                    "printable characters")
    return None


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

    def coord(self, payload: bytes, sender: int, m: int) -> Coord | None:
        """A coordination message from the agent whose key carried ``sender``, or None."""
        msg = self._decode(_coord_decoder, payload, MAX_COORD_BYTES)
        if msg is None:
            return None
        if msg.id != sender:
            return self.reject("sender does not match key")
        if len(msg.w) != m:
            return self.reject("wrong length")
        if not (0 <= msg.inc < _U32 and msg.seq >= 0):
            return self.reject("bad counter")
        if not _finite(msg.t_sim, msg.t_wall, *msg.w):
            return self.reject("not finite")
        return msg

    def pose(self, payload: bytes, n: int) -> Pose | None:
        msg = self._decode(_pose_decoder, payload, MAX_POSE_BYTES)
        if msg is None:
            return None
        if len(msg.p) != n:
            return self.reject("wrong length")
        if not (0 <= msg.inc < _U32 and msg.seq >= 0):
            return self.reject("bad counter")
        if not _finite(msg.t_sim, msg.t_wall, *msg.p):
            return self.reject("not finite")
        return msg

    def state(self, payload: bytes, sender: int | None, n: int, m: int) -> State | None:
        msg = self._decode(_state_decoder, payload, MAX_TELEMETRY_BYTES)
        if msg is None:
            return None
        if sender is None or msg.id != sender:
            return self.reject("sender does not match key")
        if len(msg.x) != n or len(msg.w) != m or len(msg.dw) != m:
            return self.reject("wrong length")
        if not (0 <= msg.inc < _U32 and msg.tick >= 0 and msg.formation >= 0):
            return self.reject("bad counter")
        if not _finite(msg.t_sim, msg.t_wall, msg.theta, *msg.w, *msg.dw, *msg.x):
            return self.reject("not finite")
        return msg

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
        if min(counters, default=0) < 0 or not 0 <= msg.inc < _U32:
            return self.reject("bad counter")
        return msg

    def leader(self, payload: bytes) -> Leader | None:
        msg = self._decode(_leader_decoder, payload, MAX_COORD_BYTES)
        if msg is None:
            return None
        if len(msg.w) != 1:
            return self.reject("wrong length")
        if not (0 <= msg.inc < _U32 and msg.seq >= 0):
            return self.reject("bad counter")
        if not _finite(msg.t_sim, msg.t_wall, *msg.w):
            return self.reject("not finite")
        return msg

    def robot_pose(self, payload: bytes, sender: int, n: int) -> RobotPose | None:
        msg = self._decode(_robot_pose_decoder, payload, MAX_POSE_BYTES)
        if msg is None:
            return None
        if msg.id != sender:
            return self.reject("sender does not match key")
        if len(msg.p) != n:
            return self.reject("wrong length")
        if not (0 <= msg.inc < _U32 and msg.seq >= 0):
            return self.reject("bad counter")
        if not _finite(msg.t_sim, msg.t_wall, msg.theta, *msg.p):
            return self.reject("not finite")
        return msg

    def command(self, payload: bytes, sender: int, size: int) -> Command | None:
        msg = self._decode(_command_decoder, payload, MAX_COORD_BYTES)
        if msg is None:
            return None
        if msg.id != sender:
            return self.reject("sender does not match key")
        if len(msg.u) != size:
            return self.reject("wrong length")
        if not (0 <= msg.inc < _U32 and msg.seq >= 0):
            return self.reject("bad counter")
        if not _finite(msg.t_sim, msg.t_wall, *msg.u):
            return self.reject("not finite")
        return msg

    def sensed(self, payload: bytes, sender: int, n: int) -> Sensed | None:
        msg = self._decode(_sensed_decoder, payload, MAX_TELEMETRY_BYTES)
        if msg is None:
            return None
        if msg.id != sender:
            return self.reject("sender does not match key")
        if len(msg.others) > MAX_SENSED or any(len(o) not in (n + 1, 2 * n + 2) for o in msg.others) \
                or len(msg.own) not in (0, n + 2):
            return self.reject("wrong length")
        if msg.seq < 0:
            return self.reject("bad counter")
        if not _finite(msg.t_sim, msg.t_wall, *msg.own, *(c for o in msg.others for c in o)):
            return self.reject("not finite")
        return msg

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

    def epoch(self, payload: bytes) -> float | None:
        """The launcher's start signal: the epoch as text (UNIX seconds)."""
        if len(payload) > MAX_EPOCH_BYTES:
            return self.reject("too large")
        try:
            value = float(payload.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            return self.reject("malformed")
        if not math.isfinite(value):
            return self.reject("not finite")
        return value
