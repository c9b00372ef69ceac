"""`dgvf replay RUN.mcap --robot I`: one robot of a recorded run again, on exactly its inputs
(the whole run onto a router is dgvf/runtime/republish.py).

Robot I's agent (agent.main.Agent) alone on a virtual clock. At each tick the
run logged (agent/inputs.py), the clock is set to the wall time the tick woke at and the agent's
rings get exactly the messages it took then, found in the log by their names; what it sends is
compared with what it sent in the run, byte for byte. The agent reads nothing else: it reads the
wall clock once a tick (the wake time, logged) and once as it begins (set here to just before its
first logged tick), and its random numbers, its incarnations, are set to the recorded ones. The
first difference is reported with its time, key, field and both values.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import msgspec

from dgvf.agent.inputs import name_of
from dgvf.recorder import channels as C
from dgvf.recorder.log import LogError, RunLog
from dgvf.runtime import protocol as P
from dgvf.runtime.clock import VirtualClock


@dataclass(frozen=True)
class Divergence:
    t: float          # s, simulated time of the message
    key: str
    field: str
    recorded: object
    replayed: object

    def __str__(self) -> str:
        return (f"first divergence at t = {self.t:.6g} s on {self.key}: {self.field}: recorded "
                f"{self.recorded!r}, replayed {self.replayed!r}")


@dataclass
class RobotReplay:
    ticks: int = 0              # ticks replayed
    first_tick: int = 0
    last_tick: int = 0
    compared: int = 0           # messages compared (identical unless divergence)
    unlogged: int = 0           # sent by the replay, missing from the log (the recorder did not get them)
    divergence: Divergence | None = None
    problem: str | None = None  # why the replay could not go on (an input not in the log)

    @property
    def identical(self) -> bool:
        """Every message compared was the same, there were some, and none is unaccounted for."""
        return self.divergence is None and self.problem is None and self.unlogged == 0 and self.compared > 0


def _fields(a, b, path: str = "") -> tuple[str, object, object] | None:
    """The first field, in the message's order, where two decoded messages differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in [*a, *(k for k in b if k not in a)]:
            if (d := _fields(a.get(k), b.get(k), f"{path}.{k}" if path else k)) is not None:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"len({path})", len(a), len(b)
        for j, (x, y) in enumerate(zip(a, b, strict=True)):
            if (d := _fields(x, y, f"{path}[{j}]")) is not None:
                return d
        return None
    return None if a == b and type(a) is type(b) else (path, a, b)


def _diff(cls: type, key: str, recorded: bytes, replayed: bytes) -> Divergence:
    a, b = (C.as_builtins(msgspec.msgpack.decode(p, type=cls)) for p in (recorded, replayed))
    found = _fields(a, b) or ("(encoding)", recorded.hex(), replayed.hex())
    return Divergence(a.get("t_sim", b.get("t_sim", float("nan"))), key, *found)


def _identity(cls: type, msg) -> int:
    """What matches a replayed message to a recorded one of the same key."""
    if cls is P.State:
        return msg.tick
    if cls is P.Stats:
        return msg.ticks
    return msg.seq   # Coord, Command


def _decoded(log: RunLog, cls: type, rec):
    try:
        return msgspec.msgpack.decode(rec.payload, type=cls)
    except (msgspec.DecodeError, msgspec.ValidationError) as e:
        raise LogError(f"{log.path}: the message on {rec.key} received at {rec.recv:.6f} is not a "
                       f"{cls.__name__} ({e})") from None


@dataclass
class RobotRecord:
    """What the log holds of robot I: the messages it could take, by name; its input log; what it sent."""

    sources: dict[int, str]                                  # input source -> key
    named: dict[tuple[int, int, int], list[tuple[float, bytes]]]   # (source, inc, seq) -> [(recv, payload)]
    ticks: list[P.TickInputs]                                # up to the first Inputs message missing
    gaps: list[int]                                          # Inputs messages missing (their seq)
    inc: int                                                 # its (first) incarnation
    sent: dict[str, dict[int, tuple[float, bytes]]]          # key -> identity -> (t_sim, payload)
    command_inc: int | None                                  # its robot link's incarnation

    def payload(self, source: int, inc: int, seq: int, now: float) -> bytes | None:
        """The message the agent took at ``now`` by this name: of several (a message that cannot be
        named, or a plant's sensing after its restart), the one received nearest that time."""
        found = self.named.get((source, inc, seq))
        return None if not found else min(found, key=lambda rp: abs(rp[0] - now))[1]


def robot_record(log: RunLog, s, i: int, outputs: dict[str, type]) -> RobotRecord:
    keys = P.Keys(s.name)
    sources = {P.INPUT_ROBOT_POSE: keys.robot_pose(i), P.INPUT_SENSED: keys.robot_sensed(i),
               P.INPUT_COMMAND: keys.command, **{j: keys.coord(j) for j in s.graph.neighbours[i]}}
    if s.spec.target is not None:
        sources[P.INPUT_LEADER] = keys.leader(s.spec.target.name)
        sources[P.INPUT_TARGET] = keys.pose(s.spec.target.name)
    source_of = {key: src for src, key in sources.items()}
    named: dict[tuple[int, int, int], list[tuple[float, bytes]]] = {}
    inputs: list[P.Inputs] = []
    outs: list[tuple[str, type, object, bytes]] = []
    for rec in log.messages():
        if rec.payload is None:
            continue
        if (src := source_of.get(rec.key)) is not None:
            named.setdefault((src, *name_of(src, rec.payload)), []).append((rec.recv, rec.payload))
        elif rec.key == keys.inputs(i):
            inputs.append(_decoded(log, P.Inputs, rec))
        elif (cls := outputs.get(rec.key)) is not None:
            outs.append((rec.key, cls, _decoded(log, cls, rec), rec.payload))
    if not inputs:
        raise LogError(f"{log.path}: robot {i} logged no inputs (a run recorded with `dgvf run`, or agents "
                       "started with --log-inputs, has them)")
    inc = inputs[0].inc   # the first incarnation's (a restart resumes from a state file, not logged)
    mine = sorted((m for m in inputs if m.inc == inc), key=lambda m: m.seq)
    gaps = sorted(set(range(mine[-1].seq + 1)) - {m.seq for m in mine})
    usable = [t for m in mine if not gaps or m.seq < gaps[0] for t in m.ticks]
    cmd = keys.robot_cmd(i)
    command_inc = next((msg.inc for key, _, msg, _ in outs if key == cmd), None)
    sent: dict[str, dict[int, tuple[float, bytes]]] = {key: {} for key in outputs}
    for key, cls, msg, payload in outs:
        if msg.inc == (command_inc if key == cmd else inc):
            sent[key].setdefault(_identity(cls, msg), (msg.t_sim, payload))
    return RobotRecord(sources, named, usable, gaps, inc, sent, command_inc)


def replay_robot_log(log: RunLog, i: int) -> RobotReplay:
    from dgvf.agent.main import Agent
    from dgvf.runtime.lockstep import Bus

    s = log.scenario()
    if not 0 <= i < s.count:
        raise LogError(f"no robot {i} in {s.name} (0..{s.count - 1})")
    if s.spec.plant.kind == "external" and s.spec.plant.format != "dgvf":
        raise LogError(f"{log.path}: robot {i}'s pose and commands are ROS 2 messages (plant.format = "
                       f"{s.spec.plant.format!r}), which the replay cannot name; it replays plant.format = 'dgvf'")
    keys = P.Keys(s.name)
    outputs = {keys.coord(i): P.Coord, keys.state(i): P.State, keys.stats(i): P.Stats, keys.robot_cmd(i): P.Command}
    record = robot_record(log, s, i, outputs)
    ticks = record.ticks
    if not ticks:
        raise LogError(f"{log.path}: the recorder did not get robot {i}'s first input log message")
    out = RobotReplay(first_tick=ticks[0].k, last_tick=ticks[0].k - 1)
    clock = VirtualClock(min(ticks[0].now, log.epoch) - 3600.0)
    bus = Bus(clock, latency=0.0)
    agent = Agent(s, i, log.time_scale, clock=clock, loader=log.loader(), say=lambda text: None)
    agent.inc = record.inc   # the random numbers an agent draws: its incarnations
    if agent.robot is not None and record.command_inc is not None:
        agent.robot.io.inc = record.command_inc
    agent.attach(bus.transport())
    rings = {key: bus.transport().ring(key, 1 << 16) for key in outputs}
    # just before the first logged tick's deadline, so that the agent begins there
    clock.set(log.epoch + (agent.grid_phase() + ticks[0].k - 0.5) * agent.period_wall)
    agent.begin(log.epoch, log.fleet_config())
    replayed: dict[str, list[bytes]] = {key: [] for key in outputs}
    for tick in ticks:
        problem = _feed(record, tick, clock, bus, agent)
        if problem is None:
            agent.wake()
            if agent.grid.k != tick.k + 1:
                problem = f"the log's tick {tick.k} was the agent's tick {agent.grid.k - 1}"
        if problem is not None:
            out.problem = problem
            break
        out.ticks += 1
        out.last_tick = tick.k
        for key, ring in rings.items():
            replayed[key].extend(ring.payloads())
    if out.problem is None and record.gaps:
        out.problem = (f"the log lacks robot {i}'s input log messages {record.gaps[:5]} (the recorder did "
                       "not get them): replayed up to the first")
    t_last = out.last_tick * agent.period
    for key, cls in outputs.items():
        mine: dict[int, tuple[float, bytes]] = {}
        for payload in replayed[key]:
            msg = msgspec.msgpack.decode(payload, type=cls)
            mine.setdefault(_identity(cls, msg), (msg.t_sim, payload))
        theirs = {ident: tp for ident, tp in record.sent[key].items() if tp[0] <= t_last + 1e-9}
        _compare(cls, key, theirs, mine, out)
    return out


def _compare(cls: type, key: str, theirs: dict, mine: dict, out: RobotReplay) -> None:
    """What the run sent on ``key`` against what the replay sent, by identity: the first
    difference (kept in ``out`` if it is the earliest so far)."""
    for ident in sorted(mine.keys() | theirs.keys()):
        a, b = theirs.get(ident), mine.get(ident)
        if a is None:          # sent in the replay, not in the log: the recorder missed it, or a divergence
            out.unlogged += 1
            continue
        if b is None:
            d = Divergence(a[0], key, f"message #{ident}", "sent", "not sent")
        elif a[1] != b[1]:
            d = _diff(cls, key, a[1], b[1])
        else:
            out.compared += 1
            continue
        if out.divergence is None or d.t < out.divergence.t:
            out.divergence = d
        return


def _feed(record: RobotRecord, tick: P.TickInputs, clock: VirtualClock, bus, agent) -> str | None:
    """The messages tick k took, on the bus at its wake time; why not, if they cannot be."""
    if tick.now < clock.now():
        return f"tick {tick.k}: the log's wall time goes back ({tick.now!r} after {clock.now()!r})"
    clock.set(tick.now)
    for source, m_inc, seq in tick.took:
        key = record.sources.get(source, f"source {source}")
        payload = record.payload(source, m_inc, seq, tick.now)
        if payload is None:
            what = ("a message it could not read, which is not in the log" if seq < 0 else
                    f"the message {seq} of incarnation {m_inc} from {key}, which is not in the log")
            return f"tick {tick.k}: the agent took {what}"
        bus.put(key, payload)
    if agent.grid.k > tick.k:
        return f"the agent is at tick {agent.grid.k}, the log at tick {tick.k}"
    return None


def replay_robot(path: str, i: int) -> int:
    try:
        r = replay_robot_log(RunLog(path), i)
    except LogError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    head = f"robot {i}: {r.ticks} ticks replayed (ticks {r.first_tick} to {r.last_tick}), {r.compared} messages"
    if r.identical:
        print(f"{head} compared: every one the same, byte for byte")
        return 0
    why = [str(r.divergence)] if r.divergence is not None else []
    if r.unlogged:
        why.append(f"{r.unlogged} messages the replay sent are not in the log (the recorder missed them, or "
                   "the agent did not send them)")
    if r.problem is not None:
        why.append(f"stopped: {r.problem}")
    if not why:
        why.append("nothing to compare (the log holds none of what it sent)")
    print(f"{head} the same; {'; '.join(why)}")
    return 1
