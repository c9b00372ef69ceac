"""`dgvf replay RUN.mcap`: a recorded run again, on a router or for one robot.

``republish``: every recorded message put again on its key, at its recorded pace (``speed``
times faster), stamps moved to now, and the epoch and fleet config answered as the launcher
did, so `dgvf monitor --scenario S` (with ``--time-scale`` the run's times the speed), a Rerun
viewer or any subscriber sees the run as it went.

``replay_robot``: robot I's agent (agent.main.Agent) alone on a virtual clock. At each tick the
run logged (agent/inputs.py), the clock is set to the wall time the tick woke at and the agent's
rings get exactly the messages it took then, found in the log by their names; what it sends is
compared with what it sent in the run, byte for byte. The agent reads nothing else: its only
wall-clock read is the tick's wake time, and its incarnation (the one random number it draws) is
set to the recorded one. The first difference is reported with its time, key, field and both
values.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import msgspec

from dgvf.agent.inputs import name_of
from dgvf.recorder import channels as C
from dgvf.recorder.log import LogError, RunLog
from dgvf.runtime import protocol as P
from dgvf.runtime import signing
from dgvf.runtime.clock import VirtualClock
from dgvf.runtime.rebuild import fleet_config


def say(text: str) -> None:
    print(f"replay: {text}", file=sys.stderr, flush=True)


# --- one robot --------------------------------------------------------------------------------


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
    a, b = (msgspec.to_builtins(msgspec.convert(msgspec.msgpack.decode(p, type=cls), C.twin(cls),
                                                from_attributes=True)) for p in (recorded, replayed))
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
class _Logged:
    """What the log holds of robot I: the messages it could take, named; its input log; what it sent."""

    sources: dict[int, str]                                 # input source -> key
    named: dict[tuple[int, int, int], bytes]                # (source, inc, seq) -> payload
    ticks: list[P.TickInputs]
    inc: int                                                # its (first) incarnation
    sent: dict[str, dict[int, tuple[float, bytes]]]         # key -> identity -> (t_sim, payload)
    command_inc: int | None                                 # its robot link's incarnation


def _logged(log: RunLog, s, i: int, outputs: dict[str, type]) -> _Logged:
    keys = P.Keys(s.name)
    sources = {P.INPUT_ROBOT_POSE: keys.robot_pose(i), P.INPUT_SENSED: keys.robot_sensed(i),
               P.INPUT_COMMAND: keys.command, **{j: keys.coord(j) for j in s.graph.neighbours[i]}}
    if s.spec.target is not None:
        sources[P.INPUT_LEADER] = keys.leader(s.spec.target.name)
        sources[P.INPUT_TARGET] = keys.pose(s.spec.target.name)
    source_of = {key: src for src, key in sources.items()}
    named: dict[tuple[int, int, int], bytes] = {}
    sent: dict[str, dict[int, tuple[float, bytes]]] = {key: {} for key in outputs}
    incs: dict[str, int] = {}
    ticks: list[P.TickInputs] = []
    for rec in log.messages():
        if rec.payload is None:
            continue
        if (src := source_of.get(rec.key)) is not None:
            named.setdefault((src, *name_of(src, rec.payload)), rec.payload)
        elif rec.key == keys.inputs(i):
            msg = _decoded(log, P.Inputs, rec)
            if incs.setdefault(rec.key, msg.inc) == msg.inc:   # the first incarnation's (a restart
                ticks.extend(msg.ticks)                        # resumes from a state file, not logged)
        elif (cls := outputs.get(rec.key)) is not None:
            msg = _decoded(log, cls, rec)
            if incs.setdefault(rec.key, msg.inc) == msg.inc:
                sent[rec.key].setdefault(_identity(cls, msg), (msg.t_sim, rec.payload))
    if not ticks:
        raise LogError(f"{log.path}: robot {i} logged no inputs (a run recorded with `dgvf run`, or agents "
                       "started with --log-inputs, has them)")
    return _Logged(sources, named, ticks, incs[keys.inputs(i)], sent, incs.get(keys.robot_cmd(i)))


def replay_robot_log(log: RunLog, i: int) -> RobotReplay:
    from dgvf.agent.main import Agent
    from dgvf.runtime.lockstep import Bus

    s = log.scenario()
    if not 0 <= i < s.count:
        raise LogError(f"no robot {i} in {s.name} (0..{s.count - 1})")
    external = s.spec.plant.kind == "external"
    if external and s.spec.plant.format != "dgvf":
        raise LogError(f"{log.path}: robot {i}'s pose and commands are ROS 2 messages (plant.format = "
                       f"{s.spec.plant.format!r}), which the replay cannot name; it replays plant.format = 'dgvf'")
    keys = P.Keys(s.name)
    outputs = {keys.coord(i): P.Coord, keys.state(i): P.State, keys.stats(i): P.Stats, keys.robot_cmd(i): P.Command}
    logged = _logged(log, s, i, outputs)
    ticks = logged.ticks
    # the clock starts just before the first logged tick's deadline, so that the agent begins there
    period_wall = 1.0 / s.spec.network.rate_hz / log.time_scale
    phase = i / s.count if s.spec.network.stagger and not external else 0.0
    first_deadline = log.epoch + (phase + ticks[0].k) * period_wall
    clock = VirtualClock(min(ticks[0].now, first_deadline - 0.5 * period_wall))
    bus = Bus(clock, latency=0.0)
    agent = Agent(s, i, log.time_scale, clock=clock, loader=log.loader(), say=lambda text: None)
    agent.inc = logged.inc   # the one random number an agent draws
    if agent.robot is not None and logged.command_inc is not None:
        agent.robot.io.inc = logged.command_inc
    agent.attach(bus.transport())
    rings = {key: bus.transport().ring(key, 1 << 16) for key in outputs}
    config = fleet_config(log)
    agent.begin(log.epoch, config if config is not None and config.seq > 0 else None)
    out = RobotReplay(first_tick=ticks[0].k)
    replayed: dict[str, list[bytes]] = {key: [] for key in outputs}
    for tick in ticks:
        clock.set(tick.now)
        for source, m_inc, seq in tick.took:
            key = logged.sources.get(source, f"source {source}")
            payload = logged.named.get((source, m_inc, seq))
            if payload is None:
                what = ("a message it could not read" if seq < 0 else
                        f"the message {seq} of incarnation {m_inc} from {key}, which is not in the log")
                out.problem = f"tick {tick.k}: the agent took {what}"
                return out
            bus.put(key, payload)
        if agent.grid.k > tick.k:
            out.problem = f"the agent is at tick {agent.grid.k}, the log at tick {tick.k}"
            return out
        agent.wake()
        out.ticks += 1
        out.last_tick = tick.k
        for key, ring in rings.items():
            replayed[key].extend(ring.payloads())
    t_last = out.last_tick * agent.period
    for key, cls in outputs.items():
        mine: dict[int, tuple[float, bytes]] = {}
        for payload in replayed[key]:
            msg = msgspec.msgpack.decode(payload, type=cls)
            mine.setdefault(_identity(cls, msg), (msg.t_sim, payload))
        theirs = {ident: tp for ident, tp in logged.sent[key].items() if tp[0] <= t_last + 1e-9}
        _compare(cls, key, theirs, mine, out)
    return out


def _compare(cls: type, key: str, theirs: dict, mine: dict, out: RobotReplay) -> None:
    """What the run sent on ``key`` against what the replay sent, by identity: the first
    difference (kept in ``out`` if it is the earliest so far)."""
    for ident in sorted(mine.keys() | theirs.keys()):
        a, b = theirs.get(ident), mine.get(ident)
        if a is None:          # sent in the replay, not in the log: the recorder did not get it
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


def replay_robot(path: str, i: int) -> int:
    try:
        r = replay_robot_log(RunLog(path), i)
    except LogError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    head = f"robot {i}: {r.ticks} ticks replayed (ticks {r.first_tick} to {r.last_tick}), {r.compared} messages"
    if r.problem is not None:
        print(f"{head} the same; stopped: {r.problem}")
        return 1
    if r.divergence is not None:
        print(f"{head} the same; {r.divergence}")
        return 1
    unlogged = f"; {r.unlogged} more sent that the log does not hold (the recorder missed them)" if r.unlogged else ""
    print(f"{head} compared: every one the same, byte for byte{unlogged}")
    return 0


# --- the whole run onto a router ---------------------------------------------------------------


def _restamped(cls: type, payload: bytes, shift: float, speed: float, t0: float) -> bytes:
    """The message with its wall-clock stamp moved as the replay moves time."""
    msg = msgspec.msgpack.decode(payload, type=cls)
    if not hasattr(msg, "t_wall"):
        return payload
    return P.encode(msgspec.structs.replace(msg, t_wall=t0 + shift + (msg.t_wall - t0) / speed))


def republish(path: str, connect: list[str], speed: float = 1.0, zenoh_config: str | None = None) -> int:
    from dgvf.runtime.net import Stop, open_session
    from dgvf.runtime.transport import ZenohTransport

    try:
        log = RunLog(path)
        records = list(log.messages())
    except LogError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if not records:
        print(f"error: {path}: no messages", file=sys.stderr)
        return 2
    keys = P.Keys(log.swarm)
    t0 = records[0].recv
    stop = Stop()
    session = open_session("client", connect, stop=stop, config_file=zenoh_config, announce=say)
    try:
        net = ZenohTransport(session)
        start = time.time() + 0.5
        shift = start - t0     # recorded wall time t -> now: start + (t - t0) / speed
        epoch = None if log.epoch is None else start + (log.epoch - t0) / speed
        reply = None if epoch is None else signing.epoch_reply(epoch, log.swarm, None)
        queryables = [net.queryable(keys.epoch, lambda: reply)]
        config = fleet_config(log)
        if config is not None and epoch is not None:
            moved = P.encode(msgspec.structs.replace(config, epoch=epoch, time_scale=config.time_scale * speed))
            queryables.append(net.queryable(keys.config, lambda: moved))
        say(f"{len(records)} messages of {log.swarm} from {path} at {speed:g}x"
            + (f"; epoch {epoch!r} (a monitor: --time-scale {log.time_scale * speed:g})" if epoch else ""))
        publishers, tokens = {}, {}
        for rec in records:
            if not stop.wait_until(start + (rec.recv - t0) / speed):
                break
            if rec.payload is None:
                if rec.put and rec.key not in tokens:
                    tokens[rec.key] = net.token(rec.key)
                elif not rec.put and rec.key in tokens:
                    tokens.pop(rec.key).undeclare()
                continue
            cls = C.kind_of(log.swarm, rec.key)
            payload = rec.payload if cls is None else _restamped(cls, rec.payload, shift, speed, t0)
            if rec.key not in publishers:
                publishers[rec.key] = net.publisher(rec.key, reliable=True)
            publishers[rec.key].put(payload)
        for token in tokens.values():
            token.undeclare()
        say("done" if not stop.stopped else f"stopped ({stop.reason})")
        return 0
    finally:
        session.close()
