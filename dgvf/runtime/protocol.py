"""What crosses the network: Zenoh keys, msgpack messages, and their validation.

Between agents only ``Coord`` travels: (w1, w2), the sender's id, a sequence number and two
times (about 40 bytes). Everything else (``State``, ``Stats``) is telemetry for the monitor and
never feeds back into control; ``Pose`` is the target's position.

Messages are msgpack arrays (msgspec structs with ``array_like``), versioned by their first
element. The decoders check size, version, types, finiteness, ranges and that the sender matches
its key; they return None for a bad message and count why, and never raise into a control loop.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import msgspec

VERSION = 1
MAX_COORD_BYTES = 64
MAX_POSE_BYTES = 96
MAX_TELEMETRY_BYTES = 65536


@dataclass(frozen=True)
class Keys:
    """Key expressions of one swarm (DESIGN.md section 4)."""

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
    seq: int          # the sender's tick index (monotonic across restarts: ticks count from the epoch)
    t_sim: float      # s, simulated time of (w1, w2)
    t_wall: float     # s, UNIX time when sent
    w1: float
    w2: float


class Pose(msgspec.Struct, array_like=True, frozen=True):
    v: int
    seq: int
    t_sim: float
    t_wall: float
    p: list[float]    # position, 2 or 3 components


class State(msgspec.Struct, array_like=True, frozen=True):
    """Telemetry: an agent's state at a tick of the shared grid (so the monitor can align samples)."""

    v: int
    id: int
    tick: int
    t_sim: float
    t_wall: float
    x: list[float]
    theta: float
    w1: float
    w2: float
    dw1: float        # w1' (for the speed error)
    dw2: float
    neighbours: int   # neighbours in the consensus sum now
    substeps: int     # integrator steps in the last tick


class LinkStats(msgspec.Struct, array_like=True, frozen=True):
    """Counters of the link into an agent from one neighbour, cumulative since the agent started."""

    sender: int
    received: int             # arrived from the network and decoded
    lost: int                 # missing sequence numbers among arrivals
    rejected: int             # malformed, wrong version, wrong sender, not finite, too large
    dropped_by_faults: int    # discarded by the injected loss model
    duplicated: int           # extra copies injected
    stale: int                # arrived older than the value already held (reordering)
    latency: list[int]        # histogram (LATENCY_EDGES_MS) of arrival-at-use minus send time
    age: list[int]            # counts of the information age at each tick, in periods (AGE_BINS)


class Stats(msgspec.Struct, array_like=True, frozen=True):
    v: int
    id: int
    t_sim: float
    t_wall: float
    ticks: int
    late_ticks: int           # ticks that started more than half a period after their deadline
    skipped_ticks: int        # deadlines missed entirely
    sent: int
    rejected_other: int       # bad messages on keys other than neighbours' (e.g. the target)
    links: list[LinkStats]


# Log-spaced histogram bins for latencies: 0.01 ms to 10 s, 10 bins per decade.
LATENCY_EDGES_MS = tuple(0.01 * 10 ** (k / 10) for k in range(61))


def latency_bin(ms: float) -> int:
    if ms <= LATENCY_EDGES_MS[0]:
        return 0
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


# Information age counts whole periods: every agent ticks on the shared grid, so the value used at
# a tick is exactly a whole number of periods old (log bins would blur 80 ms into 79-100 ms).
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


_coord_encoder = msgspec.msgpack.Encoder()
_coord_decoder = msgspec.msgpack.Decoder(Coord)
_pose_decoder = msgspec.msgpack.Decoder(Pose)
_state_decoder = msgspec.msgpack.Decoder(State)
_stats_decoder = msgspec.msgpack.Decoder(Stats)


def encode(msg) -> bytes:
    return _coord_encoder.encode(msg)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class Validator:
    """Decodes and checks messages; counts every rejection by reason (``rejected``)."""

    def __init__(self):
        self.rejected: Counter[str] = Counter()

    def _reject(self, reason: str):
        self.rejected[reason] += 1
        return None

    def _decode(self, decoder, payload: bytes, limit: int):
        if len(payload) > limit:
            return self._reject("too large")
        try:
            msg = decoder.decode(payload)
        except (msgspec.DecodeError, msgspec.ValidationError):
            return self._reject("malformed")
        if msg.v != VERSION:
            return self._reject("version")
        return msg

    def coord(self, payload: bytes, sender: int) -> Coord | None:
        """A coordination message from the agent whose key carried ``sender``, or None."""
        msg = self._decode(_coord_decoder, payload, MAX_COORD_BYTES)
        if msg is None:
            return None
        if msg.id != sender:
            return self._reject("sender does not match key")
        if msg.seq < 0 or not _finite(msg.t_sim, msg.t_wall, msg.w1, msg.w2):
            return self._reject("out of range")
        return msg

    def pose(self, payload: bytes, n: int) -> Pose | None:
        msg = self._decode(_pose_decoder, payload, MAX_POSE_BYTES)
        if msg is None:
            return None
        if len(msg.p) != n or msg.seq < 0 or not _finite(msg.t_sim, msg.t_wall, *msg.p):
            return self._reject("out of range")
        return msg

    def state(self, payload: bytes, sender: int | None, n: int) -> State | None:
        msg = self._decode(_state_decoder, payload, MAX_TELEMETRY_BYTES)
        if msg is None:
            return None
        if sender is None or msg.id != sender:
            return self._reject("sender does not match key")
        if len(msg.x) != n or not _finite(msg.t_sim, msg.theta, msg.w1, msg.w2, msg.dw1, msg.dw2, *msg.x):
            return self._reject("out of range")
        return msg

    def stats(self, payload: bytes, sender: int | None) -> Stats | None:
        msg = self._decode(_stats_decoder, payload, MAX_TELEMETRY_BYTES)
        if msg is None:
            return None
        if sender is None or msg.id != sender:
            return self._reject("sender does not match key")
        lat_bins = len(LATENCY_EDGES_MS) - 1
        for link in msg.links:
            if len(link.latency) != lat_bins or len(link.age) != AGE_BINS or min(
                    link.received, link.lost, link.rejected, link.dropped_by_faults, link.duplicated,
                    link.stale, *link.latency, *link.age) < 0:
                return self._reject("out of range")
        return msg
