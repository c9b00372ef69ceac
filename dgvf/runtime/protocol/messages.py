"""The messages: msgpack arrays (msgspec structs with ``array_like``), versioned by their first
element, with the size each may have on the wire."""

from __future__ import annotations

from typing import Literal

import msgspec

from dgvf.runtime import signing

VERSION = 2
MAX_COORD_BYTES = 96
MAX_POSE_BYTES = 96
MAX_EVENT_BYTES = 1024
MAX_TELEMETRY_BYTES = 65536
MAX_EPOCH_BYTES = 96  # the epoch as text and a 128-bit tag in hex
MAX_RECONFIG_BYTES = 8192
MAX_OVERRIDES = 64        # overrides a reconfiguration may carry
MAX_OVERRIDE_CHARS = 1024
MAX_COORDINATES = 8       # virtual coordinates per robot a receiver decodes at most
MAX_SENSED = 64          # robots a sensed message may list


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
    incarnations: int = 0     # changes of the sender's incarnation admitted (its restarts)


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


class TickInputs(msgspec.Struct, array_like=True, frozen=True):
    """What an agent took off the network at one tick: each message named by its source (a
    neighbour's id, or one of the INPUT_* codes), incarnation and sequence number."""

    k: int                    # the tick
    now: float                # s, UNIX time the tick woke at (every stamp of the tick is this)
    took: list[list[int]]     # [source, inc, seq] per message taken, in the order taken


#: sources of an agent's inputs other than its neighbours (TickInputs.took)
INPUT_LEADER, INPUT_TARGET, INPUT_ROBOT_POSE, INPUT_SENSED, INPUT_COMMAND = -1, -2, -3, -4, -5


class Inputs(msgspec.Struct, array_like=True, frozen=True):
    """An agent's input log, on ``agent/<id>/inputs`` when the run is recorded (about once a
    simulated second): what `dgvf replay --robot` feeds the agent again, tick by tick. A message
    it could not name (not decodable) has inc and seq -1."""

    v: int
    id: int
    inc: int
    seq: int                  # this incarnation's Inputs messages, from 0
    ticks: list[TickInputs]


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


class PlantStatus(msgspec.Struct, array_like=True, frozen=True):
    """The plant's account of its world, on ``plant/status`` (twice a simulated second, and at
    once after a new collision, a second behind or a reset of the world): how fast its world runs
    against the clock and what the robots' bodies did, which no agent's telemetry can say."""

    v: int
    inc: int
    seq: int
    t_sim: float
    t_wall: float
    engine: Literal["kinematic", "mujoco"]
    real_time_factor: float    # simulated s per wall s of the plant's world (0: not measured yet)
    behind: int                # simulated seconds in which the world ran slower than the clock
    missed: int                # plant ticks missed
    closest: float             # m, the closest two robots came (true positions, every tick; -1: one robot)
    closest_t: float           # s, when
    collisions: list[list[int]] = []   # [i, j, contacts begun] per pair that touched
    contact_time: float = 0.0  # s, simulated: how long robots touched, all pairs
    resets: int = 0            # times the physics diverged and MuJoCo reset the world to its start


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
    mac: bytes = b""          # the launcher's tag under the run key (dgvf.runtime.signing)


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


_encoder = msgspec.msgpack.Encoder()


def encode(msg) -> bytes:
    return _encoder.encode(msg)


def signed_event(event: Event, swarm: str, key: bytes | None) -> Event:
    """The event with its tag under the run key (unchanged without a key)."""
    if key is None:
        return event
    return msgspec.structs.replace(event, mac=signing.tag(key, "event", swarm, event_body(event)))


def event_body(event: Event) -> bytes:
    """What an event's tag covers: the whole event but the tag."""
    return encode(msgspec.structs.replace(event, mac=b""))


def overrides_problem(items: list[str]) -> str | None:
    """Why these `--set` overrides cannot travel in a reconfiguration or a fleet's config, or None."""
    if len(items) > MAX_OVERRIDES:
        return f"{len(items)} overrides, more than the {MAX_OVERRIDES} a message carries"
    for o in items:
        if not (0 < len(o) <= MAX_OVERRIDE_CHARS and "=" in o and o.isprintable()):
            return (f"{o[:40]!r}...: an override is KEY=VALUE on one line of at most {MAX_OVERRIDE_CHARS} "
                    "printable characters")
    return None
