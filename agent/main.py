"""`dgvf agent --scenario S --id I`: one robot as its own OS process.

The loop ticks at the scenario's rate on a grid shared by every process (tick k at wall time
epoch + k T / time_scale, simulated time k T; with network.stagger robot i of N runs it i/N of a
period later): no drift; late ticks are counted, and periods missed entirely are skipped and
integrated over (still reporting the last telemetry tick among them). At each tick the agent

1. receives: takes what arrived from each neighbour (and the target, if it tracks it), checks
   each message's form (dgvf.runtime.protocol) and values (dgvf.runtime.admission), passes the
   admitted ones through the link's injected faults and applies those that are due;
2. publishes its own w at the tick's time, and telemetry for the monitor at a lower rate (in a
   recorded run also which messages each tick took, agent/inputs.py);
3. integrates its plant and virtual coordinates to the next tick with the field, each
   neighbour's value predicted to the present and silent neighbours left out; a step that fails
   or leaves the bounds is refused and the robot holds its last good state (agent/loop.py).

A live reconfiguration (`dgvf command`, dgvf.runtime.reconfig) is admitted when it arrives and
applied at the start of the first tick at or after its t_apply, the same tick for every robot;
an agent that starts later asks the launcher for the latest one first.

Inputs are bounded: each subscription is a ring of a few messages, newest kept, so a flood on one
key costs that key's messages only and never delays the others (the Python side sees at most
the ring per tick). It knows only its own state and its neighbours' messages. SIGINT or SIGTERM
ends it at the next tick with its session closed.
"""

from __future__ import annotations

import gc
import math
import os
import sys
from collections import Counter
from typing import NamedTuple

from dgvf.core.estimation import TargetEstimator
from dgvf.core.limits import derive, widen
from dgvf.core.scenario import Scenario, live, load
from dgvf.runtime import protocol
from dgvf.runtime.admission import CoordAdmission, PoseAdmission
from dgvf.runtime.clock import WALL, Grid
from dgvf.runtime.faults import LinkImpairment, link_spec
from dgvf.runtime.net import Stop, fetch_epoch, open_session
from dgvf.runtime.reconfig import Reconfigurations, fleet_config
from dgvf.runtime.schedule import LinkSchedule, target_cuts, windows
from dgvf.runtime.transport import ZenohTransport

from .inputs import InputLog
from .loop import ClosedLoop
from .neighbours import Link, NeighbourTable
from .resume import StateFile
from .trigger import EventTrigger

# Ring sizes: a neighbour sends one message per tick, the target rate / tick rate per tick.
COORD_RING = 8
COMMAND_RING = 4
GUARD_LOG_EVERY = 5.0  # s of wall time between repeated guard reports


class Outbox(NamedTuple):
    """What one tick publishes (None: nothing on that key this tick)."""

    coord: bytes | None        # agent/<i>/coord: w
    state: bytes | None        # agent/<i>/state: telemetry
    skipped_state: bytes | None  # agent/<i>/state: that of a telemetry tick skipped over, sent first
    stats: bytes | None        # agent/<i>/stats: counters
    command: bytes | None      # the robot's command (external plant)


def log(i: int, text: str) -> None:
    print(f"agent {i}: {text}", file=sys.stderr, flush=True)


class Agent:
    def __init__(self, s: Scenario, i: int, time_scale: float, external_faults: bool = False,
                 state_file: str | None = None, loader=None, clock=WALL, say=None, log_inputs: bool = False):
        net = s.spec.network
        self.s, self.i, self.n = s, i, s.n
        self.clock = clock                        # dgvf.runtime.clock: the wall, or a test's
        self.log = say or (lambda text: log(i, text))
        self.keys = protocol.Keys(s.name)
        self.inc = protocol.new_incarnation()
        # a recorded run: which messages each tick took, for a replay (agent/inputs.py)
        self.input_log = InputLog(i, self.inc) if log_inputs else None
        self.seq = 0
        self.period = 1.0 / net.rate_hz           # simulated seconds per tick
        self.period_wall = self.period / time_scale
        self.telemetry_every = s.telemetry_ticks  # the monitor samples on the same ticks
        self.stats_every = max(1, round(net.rate_hz))  # about once per simulated second
        self.neighbours = s.graph.neighbours[i]
        self.m = s.m
        self.limits = limits = derive(s)
        speeds = s.speeds
        # a neighbour's tick may run ahead of ours by a period, its clock by the allowed skew
        lead = 2 * self.period + limits.clock_skew * time_scale
        gap_limit = max(1, math.ceil(net.neighbour_timeout * net.rate_hz))
        # on events a sender may skip many ticks, so a gap of a few numbers can also be an outage:
        # g missing numbers are losses only if the silence could have held g + 1 intervals between
        # messages of a live sender, each at most a heartbeat (rounded to a tick) (agent/neighbours.py)
        event = net.trigger == "event"
        silence = net.event.heartbeat + self.period if event else None
        self.rejected: Counter[str] = Counter()   # every input dropped, by reason
        self.validator = protocol.Validator()
        self.validator.rejected = self.rejected
        faults = s.spec.faults
        seed = faults.seed if faults is not None else 0
        ws = windows(faults)
        self.links = []
        for j in self.neighbours:
            spec = link_spec(faults, i, j)
            imp = LinkImpairment(spec, seed, i, j, time_scale) if spec.active else None
            ref = s.references(j)
            admission = CoordAdmission(limits, speeds, ref, lead, self.period, net.neighbour_timeout)
            self.links.append(Link(j, ref, admission, imp,
                                   loss_gap_limit=gap_limit, loss_silence=silence,
                                   schedule=LinkSchedule(ws, i, j, seed, time_scale, network=not external_faults),
                                   rejected=self.rejected))
        # a pinned target: the directed edge from its own parameter w1_L(t), heard like a neighbour
        self.leader_link = None
        leader = s.leader
        if leader is not None and leader.hears(i):
            ref = (leader.start,)
            admission = CoordAdmission(limits, (leader.rate,), ref, lead, self.period, net.neighbour_timeout)
            self.leader_link = Link(-1, ref, admission, None, loss_gap_limit=gap_limit, rejected=self.rejected)
        self.table = NeighbourTable(self.links, speeds, net.neighbour_timeout, net.prediction == "nominal",
                                    self.period)
        # network.trigger = "event": publish w only when the neighbours' prediction of it is off
        self.trigger = EventTrigger(net.event, self.period, net.prediction == "nominal") if event else None
        self.estimator = None
        self.target_admission = None
        self.target_cuts = [] if external_faults else target_cuts(ws, i)
        target_fn = None
        tracking = s.group_of(i).tracking
        if tracking is not None:
            est = self.estimator = TargetEstimator(self.n, tracking.estimator.window, tracking.estimator.order)
            target_fn = est.estimate if tracking.feed_forward else (lambda t: (est.latest(), None))
            self.target_admission = PoseAdmission(limits, limits.target_speed, s.spec.target.noise_std, lead,
                                                  1.0 / s.spec.target.rate_hz)
            self.target_ring = max(8, 2 * math.ceil(s.spec.target.rate_hz / net.rate_hz) + 4)
        self.loop = ClosedLoop(s, i, self.table, target_fn, limits,
                               leader=self._leader if self.leader_link is not None else None)
        # an external plant: the robot reports its pose and takes commands (agent/robot.py, its
        # safety filter and ROS 2 codecs imported only then)
        self.robot = None
        if s.spec.plant.kind == "external":
            from .robot import Robot

            self.robot = Robot(s, i, limits, lead, self.validator, self.rejected, clock)
        self.state_file = StateFile(state_file, self.n + 1 + self.m) if state_file and self.robot is None else None
        # live reconfigurations: loader(overrides) is this scenario with them (its own --set first)
        self.reconfig = Reconfigurations(s, loader or (lambda extra: load(s.spec.name, extra)), self.period,
                                         self.rejected)
        self.phase = (0.0,) * self.m
        self.fleet_phase: tuple[int, tuple[float, ...]] | None = None  # (seq, phase) restored at a start
        self.ticks = self.late = self.skipped = self.sent = self.substeps = 0
        self.epoch = 0.0
        self._told: set[str] = set()
        self._guard_logged = -math.inf

    # --- network ----------------------------------------------------------------------------------

    def attach(self, net) -> None:
        """Publishers and bounded rings on ``net`` (dgvf.runtime.transport)."""
        keys = self.keys
        self.pub = net.publisher(keys.coord(self.i), realtime=True, express=True)
        self.pub_state = net.publisher(keys.state(self.i))
        self.pub_stats = net.publisher(keys.stats(self.i))
        self.subs = [(link, net.ring(keys.coord(link.sender), COORD_RING)) for link in self.links]
        self.target_sub = None
        self.subscribed = [keys.coord(j) for j in self.neighbours]
        if self.estimator is not None:
            key = keys.pose(self.s.spec.target.name)
            self.target_sub = net.ring(key, self.target_ring)
            self.subscribed.append(key)
        self.leader_sub = None
        if self.leader_link is not None:
            key = keys.leader(self.s.spec.target.name)
            self.leader_sub = net.ring(key, COORD_RING)
            self.subscribed.append(key)
        if self.robot is not None:
            self.robot.attach(net)
            self.subscribed.append(self.robot.io.pose_key)
        self.command_sub = net.ring(keys.command, COMMAND_RING)
        self.subscribed.append(keys.command)
        log = self.input_log
        if log is not None:
            self.pub_inputs = net.publisher(keys.inputs(self.i))
            self.subs = [(link, log.wrap(sub, link.sender)) for link, sub in self.subs]

            def wrap(ring, source):
                return None if ring is None else log.wrap(ring, source)

            self.target_sub = wrap(self.target_sub, protocol.INPUT_TARGET)
            self.leader_sub = wrap(self.leader_sub, protocol.INPUT_LEADER)
            self.command_sub = wrap(self.command_sub, protocol.INPUT_COMMAND)
            if self.robot is not None:
                self.robot.pose_sub = wrap(self.robot.pose_sub, protocol.INPUT_ROBOT_POSE)
                self.robot.sensed_sub = wrap(self.robot.sensed_sub, protocol.INPUT_SENSED)
        self.token = net.token(keys.alive("agent", self.i))

    def receive(self, now: float, t: float) -> None:
        """Everything in the rings (at most their sizes: nothing can make this take longer)."""
        for link, sub in self.subs:
            for payload in sub.payloads():
                self.accept(link, payload, now, t)
        if self.target_sub is not None:
            for payload in self.target_sub.payloads():
                self.accept_pose(payload, now, t)
        if self.leader_sub is not None:
            for payload in self.leader_sub.payloads():
                self.accept_leader(payload, now, t)
        if self.robot is not None:
            self.robot.receive(now, t)
        commands = self.command_sub.payloads()
        if commands:
            self.accept_commands(commands, t)

    def _leader(self, t: float) -> float | None:
        """w1_L(t): the target's parameter predicted to t, or None while it is silent."""
        v = self.leader_link.value
        if v is None or t - v.t_sim > self.s.spec.network.neighbour_timeout:
            return None
        return v.w[0] + self.s.leader.rate * (t - v.t_sim)

    # --- inputs -----------------------------------------------------------------------------------

    def accept(self, link: Link, payload: bytes, now: float, t: float) -> None:
        """One coordination message off the network: admitted, or counted and dropped."""
        msg = self.validator.coord(payload, link.sender, self.m)
        if msg is None:
            link.rejected += 1
            self._tell(f"agent {link.sender}", self.validator.last, None, t)
        elif (reason := link.arrive(msg, now, t)) is not None:
            self._tell(f"agent {link.sender}", reason, msg, t)

    def accept_pose(self, payload: bytes, now: float, t: float) -> None:
        msg = self.validator.pose(payload, self.n)
        if msg is None:
            self._tell("the target", self.validator.last, None, t)
            return
        if any(w.active(t) for w in self.target_cuts):
            return
        reason = self.target_admission.check(msg, t, now)
        if reason is not None:
            self.rejected[reason] += 1
            self._tell("the target", reason, msg, t)
            return
        self.target_admission.admit(msg)
        self.estimator.update(msg.t_sim, tuple(msg.p))

    def accept_leader(self, payload: bytes, now: float, t: float) -> None:
        msg = self.validator.leader(payload)
        if msg is None:
            self._tell("the target (leader)", self.validator.last, None, t)
        elif (reason := self.leader_link.arrive(msg, now, t)) is not None:
            self._tell("the target (leader)", reason, msg, t)

    def accept_commands(self, payloads: list[bytes], t: float) -> None:
        """Reconfigurations off the network: admitted to wait for their tick, or counted and dropped."""
        before = self.rejected.total()
        msg = self.reconfig.receive(payloads, round(t / self.period))
        if msg is not None:
            self.log(f"reconfiguration {msg.seq} admitted: applies at t = {msg.t_apply:g} s")
        elif (self.rejected.total() > before
              and (reason := f"command: {self.reconfig.validator.last}") not in self._told):
            self._told.add(reason)  # one line per reason, as for other inputs; the counts go in Stats
            self.log(f"refused a reconfiguration at t = {t:.2f} s: {self.reconfig.last_problem}; "
                        f"further ones ({reason}) are counted")

    def reconfigure_due(self, k: int, t: float) -> None:
        """Switch to a reconfiguration whose tick has come: references, speeds, curves, gains and
        the bounds of what is believed (never tighter: the old formation's values are in flight)."""
        due = self.reconfig.due(k)
        if due is None:
            return
        msg, old, new = due
        if self.fleet_phase is not None and self.fleet_phase[0] == msg.seq:  # the launcher's, at a start
            self.phase = self.fleet_phase[1]
        else:  # from the speeds before and after, at the change's t_apply
            self.phase = live.phase(old, new, msg.t_apply, self.phase)
        self.limits = widen(self.limits, derive(new))
        speeds = new.speeds
        for link in self.links:
            link.ref = new.references(link.sender)
            a = link.admission
            a.ref = tuple(r + p for r, p in zip(link.ref, self.phase, strict=True))
            a.speeds, a.limits = speeds, self.limits
        if self.leader_link is not None:
            self.leader_link.admission.limits = self.limits
        if self.target_admission is not None:
            self.target_admission.limits = self.limits
        if self.robot is not None:  # a faster robot (robot.v_max) must not look unreachable
            self.robot.admission.limits = self.limits
            self.robot.admission.speed = max(self.robot.admission.speed, self.limits.robot_speed)
        self.table.speeds = speeds
        self.loop.reconfigure(new, self.i, self.phase, self.limits)
        self.s = new
        if self.trigger is not None:  # the receivers now predict with the new speeds: tell them at once
            self.trigger.reset()
        self.log(f"reconfiguration {msg.seq} applied at t = {t:.3f} s (tick {k}): "
                    f"{'; '.join(live.describe(old, new))}")

    def _tell(self, source: str, reason: str, msg, t: float) -> None:
        """One log line per reason (the counts go to the monitor in Stats)."""
        if reason not in self._told:
            self._told.add(reason)
            detail = f" (its time {msg.t_sim:.6g} s, ours {t:.6g} s)" if msg is not None else ""
            self.log(f"dropped a message from {source}: {reason}{detail}; further ones are counted")

    # --- outputs ----------------------------------------------------------------------------------

    # Every message of a tick is stamped with the wall time the tick woke at (``now``): one read
    # of the clock per tick, so that a replay on the recorded times sends the same bytes.

    def coord_payload(self, t: float, now: float) -> bytes:
        n, y, P = self.n, self.loop.y, protocol
        msg = P.Coord(P.VERSION, self.i, self.inc, self.seq, t, now, list(y[n + 1:]))
        self.seq += 1
        return P.encode(msg)

    def state_payload(self, k: int, t: float, now: float) -> bytes:
        n, y, P = self.n, self.loop.y, protocol
        F = self.loop.rates(t)
        stopped = self.robot is not None and self.robot.stopped
        return P.encode(P.State(P.VERSION, self.i, self.inc, k, t, now, list(y[:n]), y[n],
                                list(y[n + 1:]), list(F[n + 1:]), self.table.active, self.substeps,
                                self.loop.holding, stopped, self.reconfig.seq))

    def stats_payload(self, t: float, now: float) -> bytes:
        P, r = protocol, self.robot
        return P.encode(P.Stats(P.VERSION, self.i, self.inc, t, now, self.ticks, self.late,
                                self.skipped, self.sent, self.loop.guard_events, r.filtered if r else 0,
                                r.sidesteps if r else 0, dict(self.rejected),
                                [link.stats() for link in self.links]))

    # --- the tick ---------------------------------------------------------------------------------

    def adopt(self, config: protocol.FleetConfig, k: int) -> None:
        """Before the first tick k: the fleet's latest reconfiguration (the launcher's answer),
        with the phase its speed changes left, applied now if its tick is past."""
        if len(config.phase) == self.m:
            self.fleet_phase = (config.seq, tuple(config.phase))
        if self.reconfig.restore(config, k) is not None:
            self.log(f"could not take the fleet's reconfiguration {config.seq}: {self.reconfig.last_problem}")
        self.reconfigure_due(k, k * self.period)

    def start(self, epoch: float, k: int) -> None:
        """Before the first tick k: resume the plant where an earlier incarnation left it."""
        self.epoch = epoch
        if self.robot is not None:
            self.robot.io.epoch, self.robot.io.scale = epoch, self.period / self.period_wall
        self.joined = k == 0 or not self.links   # a late start joins from its neighbours' consensus
        self.join_deadline = k * self.period + self.s.spec.network.neighbour_timeout
        self.t_state = k * self.period             # the simulated time the plant state is at
        if self.state_file is not None and k > 0:
            rec = self.state_file.read(epoch)
            if rec is not None and rec[0] <= self.t_state + 1e-9:
                t_rec, y = rec
                n = self.n
                dt = self.t_state - t_rec  # w goes on at w*' meanwhile; the robot itself stood still
                y = (*y[:n + 1], *(w + s * dt for w, s in zip(y[n + 1:], self.loop.speeds, strict=True)))
                if self.loop.resume(y, self.t_state):
                    self.log(f"resumed at x = ({', '.join(f'{c:.3f}' for c in y[:n])}) from {self.state_file.path} "
                                f"(written at t = {t_rec:.2f} s)")

    def tick(self, k: int, t: float, now: float) -> Outbox:
        """One tick after receiving: what to publish."""
        self.ticks += 1
        self.reconfigure_due(k, t)
        self.table.release(now, t)
        if not self.joined:
            self.joined = self.loop.join(t) or t >= self.join_deadline
            if self.joined:
                self.log(f"joined at t = {t:.2f} s from {self.table.active} neighbours")
        coord = state = skipped_state = stats = None
        robot = self.robot
        if robot is not None and robot.fresh(t):  # the measured pose, predicted to t, replaces the integrated one
            self.loop.measure(*robot.predicted(t))
        ready = self.joined and (self.estimator is None or self.estimator.ready) and (
            robot is None or robot.pose is not None)
        if ready:
            if robot is None and self.t_state < t - 1e-12:     # ticks were skipped
                skipped_state = self.catch_up(k, t, now)
            if self.trigger is None or self.trigger.due(t, self.loop.y[self.n + 1:], self.table.speeds):
                coord = self.coord_payload(t, now)
                self.sent += 1
            if k % self.telemetry_every == 0:
                state = self.state_payload(k, t, now)
        elif self.trigger is not None:  # silent meanwhile: the receivers' last sample has lapsed
            self.trigger.reset()
        start = self.loop.y
        if ready and not (robot is not None and robot.stopped):
            self.substeps = self.loop.advance(t, t + self.period)
            if self.loop.holding and now - self._guard_logged > GUARD_LOG_EVERY:
                self._guard_logged = now
                self.log(f"holding its last good state at t = {t:.2f} s: {self.loop.last_problem} "
                            f"({self.loop.guard_events} refused steps so far)")
        command = None
        if robot is not None:  # a command every tick: the loop's motion over this tick, or a stop
            u = robot.command(self.loop, t, ready, start)
            command = robot.io.encode_command(t, u, now)
        if k % self.stats_every == 0:
            stats = self.stats_payload(t, now)
        self.t_state = t + self.period        # a robot waiting to start stays where it is
        if self.state_file is not None:
            self.state_file.write(self.epoch, self.t_state, self.loop.y)
        return Outbox(coord, state, skipped_state, stats, command)

    def catch_up(self, k: int, t: float, now: float) -> bytes | None:
        """Integrate over the ticks skipped before tick k. Returns the state at the last telemetry
        tick among them, if any: the monitor's sample at a tick waits for every robot, and at the
        end of a run that sample decides whether the run completed."""
        k_tel = (k - 1) // self.telemetry_every * self.telemetry_every
        t_tel = k_tel * self.period
        skipped_state = None
        if t_tel >= self.t_state - 1e-12:
            if t_tel > self.t_state + 1e-12:
                self.loop.advance(self.t_state, t_tel)
            skipped_state = self.state_payload(k_tel, t_tel, now)
            self.t_state = t_tel
        self.loop.advance(self.t_state, t)
        return skipped_state

    def grid_phase(self) -> float:
        """Where this agent ticks in a period of the fleet's grid: i / N with network.stagger."""
        return self.i / self.s.count if self.s.spec.network.stagger and self.robot is None else 0.0

    def begin(self, epoch: float, config: protocol.FleetConfig | None = None) -> None:
        """Join the fleet's grid at the first tick not yet past: tick k, simulated time k T, at
        wall time epoch + (k + phase) T_wall (``grid_phase``)."""
        period_wall, net, phase = self.period_wall, self.s.spec.network, self.grid_phase()
        self.grid = grid = Grid(epoch + phase * period_wall, period_wall, self.clock.now())
        if config is not None and config.seq > 0:  # the fleet was reconfigured before this start
            self.adopt(config, grid.k)
        self.start(epoch, grid.k)
        self.log(f"running as pid {os.getpid()} (incarnation {self.inc:08x}): {net.rate_hz:g} Hz "
                    + (f"({phase * period_wall * 1e3:.1f} ms after the grid) " if phase else "")
                    + f"from tick {grid.k}; subscribes to: {' '.join(self.subscribed)}")

    def next_wake(self) -> float:
        return self.grid.deadline()

    def wake(self) -> None:
        """The tick that is due: receive, tick, publish (periods missed entirely are skipped)."""
        grid = self.grid
        now = self.clock.now()
        jump, lateness = grid.arrive(now)
        self.skipped += jump
        if lateness > 0.5 * self.period_wall:
            self.late += 1
        k = grid.k
        t = k * self.period
        if self.input_log is not None:
            self.input_log.begin(k, now)
        self.receive(now, t)
        out = self.tick(k, t, now)
        if out.coord is not None:
            self.pub.put(out.coord)
        if out.skipped_state is not None:
            self.pub_state.put(out.skipped_state)
        if out.state is not None:
            self.pub_state.put(out.state)
        if out.stats is not None:
            self.pub_stats.put(out.stats)
        if out.command is not None:
            self.robot.cmd_pub.put(out.command, attachment=self.robot.io.attachment)
        if self.input_log is not None and (out.stats is not None or self.input_log.full):
            self.flush_inputs()
        grid.k += 1

    def flush_inputs(self) -> None:
        if (payload := self.input_log.payload()) is not None:
            self.pub_inputs.put(payload)

    def run(self, epoch: float, stop: Stop, config: protocol.FleetConfig | None = None) -> None:
        self.begin(epoch, config)
        gc.freeze()  # start-up objects never die: keep collections from walking them every tick
        while self.clock.sleep_until(self.next_wake(), stop):
            self.wake()
        if self.input_log is not None:
            self.flush_inputs()
        self.log(f"stopping ({stop.reason}) after {self.ticks} ticks, {self.late} late, "
                    f"{self.skipped} skipped; {self.loop.guard_events} refused steps; "
                    f"dropped: {dict(self.rejected) or 'nothing'}"
                    + (f"; sent {self.sent} ({dict(self.trigger.why)})" if self.trigger is not None else "")
                    + (f"; robot stopped for {self.robot.stopped_ticks} ticks" if self.robot is not None else ""))


def run(s: Scenario, i: int, connect: list[str], epoch: float | None = None, time_scale: float = 1.0,
        parent_pid: int | None = None, credentials=None, zenoh_config: str | None = None,
        external_faults: bool = False, state_file: str | None = None, loader=None,
        log_inputs: bool = False) -> int:
    if not 0 <= i < s.count:
        log(i, f"no robot {i} in {s.name} (0..{s.count - 1})")
        return 2
    agent = Agent(s, i, time_scale, external_faults, state_file, loader, log_inputs=log_inputs)
    stop = Stop(parent_pid)
    session = open_session("client", connect, stop=stop, credentials=credentials, config_file=zenoh_config,
                           announce=lambda text: log(i, text))
    try:
        net = ZenohTransport(session)
        agent.attach(net)
        if epoch is None:
            epoch = fetch_epoch(net, agent.keys, stop, lambda text: log(i, text))
        if epoch is not None:
            # after subscribing to commands, so that none falls between the answer and the subscription
            config = fleet_config(agent.keys, net, timeout=0.5)
            agent.run(epoch, stop, config)
        agent.token.undeclare()
        return 0
    finally:
        if agent.state_file is not None:
            agent.state_file.close()
        session.close()
