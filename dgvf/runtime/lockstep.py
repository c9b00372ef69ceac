"""A whole fleet in one process on virtual time: the real process loops, no processes, no network.

The agents, the target, the plant and the monitor are the classes the real processes run
(agent.main.Agent, target.main.Target, plant.main.Plant, monitor.main.Monitor), each on a
``VirtualClock`` (dgvf.runtime.clock) and attached to an in-memory bus with the transport calls
of dgvf.runtime.transport. A driver wakes each one at its own next deadline, in time order, so
the fleet runs in lock step as fast as the CPU allows and the same way every time: what a
run shows is the control logic's, not the machine's load.

Messages carry the real codecs, pass the real admission, and go through each agent's own link
faults (delay, loss, partitions: the agents apply them on the receive side in real runs too). A
put is delivered ``latency`` wall seconds later into the bounded rings of the subscribers whose
key expression matches. The schedule's process faults are executed by the launcher's own
injector (dgvf.runtime.injector) on these loops instead of processes: ``kill`` drops an agent
(its liveliness token goes) and starts a new one from its state file at the heal, ``pause``
stops waking it, ``target_blackout`` the target, and ``router_restart`` makes the bus carry
nothing (and drop every token) for its window.

What this cannot show is what only processes and a network can break (signals, sockets,
scheduling, a real router): tests/test_runtime.py, tests/test_reliability.py, tests/test_real_robots.py
and tests/test_containers.py run those with real processes.

    from dgvf.runtime.lockstep import Lockstep
    run = Lockstep("paper-experiment-circle", ["duration=20"])
    summary = run.run()          # the monitor's summary, as `dgvf run` writes it
    run.agents[2].sent           # and every process's own state
"""

from __future__ import annotations

import heapq
import signal
import tempfile
from collections import deque
from pathlib import Path

from dgvf.agent.main import Agent
from dgvf.core.scenario import load
from dgvf.monitor.main import Monitor
from dgvf.plant.main import Plant
from dgvf.runtime import protocol
from dgvf.runtime.clock import VirtualClock
from dgvf.runtime.command import ConfigStore
from dgvf.runtime.injector import Injector
from dgvf.runtime.reconfig import fleet_config
from dgvf.runtime.schedule import windows
from dgvf.runtime.transport import Sample
from dgvf.target.main import Target

WALL0 = 1.7e9       # s: the virtual clock's start, a plausible UNIX time
START_DELAY = 0.5   # s of wall time from the start to the epoch, as the launcher gives
LAUNCHER_POLL = 0.05  # s: the launcher's loop (faults are executed at its wakes)


def matches(expr: str, key: str) -> bool:
    """Zenoh key-expression matching for ``*`` (one chunk) and ``**`` (any number of chunks)."""
    return _match(expr.split("/"), key.split("/"))


def _match(e: list[str], k: list[str]) -> bool:
    if not e:
        return not k
    if e[0] == "**":
        return any(_match(e[1:], k[j:]) for j in range(len(k) + 1))
    return bool(k) and (e[0] == "*" or e[0] == k[0]) and _match(e[1:], k[1:])


class Ring:
    """A subscriber's ring: the newest ``size`` samples delivered since the last take."""

    def __init__(self, clock: VirtualClock, size: int):
        self.clock, self.size = clock, size
        self.queue: deque[tuple[float, Sample]] = deque()   # (delivery time, sample), in time order

    def push(self, due: float, sample: Sample) -> None:
        self.queue.append((due, sample))
        self._evict()

    def _evict(self) -> None:
        q, now = self.queue, self.clock.now()
        while len(q) > self.size and q[self.size][0] <= now:   # more than `size` delivered: the oldest go
            q.popleft()

    def samples(self) -> list[Sample]:
        self._evict()
        q, now, out = self.queue, self.clock.now(), []
        while q and q[0][0] <= now:
            out.append(q.popleft()[1])
        return out

    def payloads(self) -> list[bytes]:
        return [s.payload for s in self.samples()]

    def undeclare(self) -> None:
        self.queue.clear()


class Publisher:
    def __init__(self, bus: Bus, key: str):
        self.bus, self.key = bus, key

    def put(self, payload: bytes, attachment: bytes | None = None) -> None:
        self.bus.put(self.key, payload, attachment)


class Token:
    def __init__(self, bus: Bus, key: str):
        self.bus, self.key = bus, key
        bus.declare_token(key)

    def undeclare(self) -> None:
        self.bus.undeclare_token(self.key)


class Bus:
    """Loopback delivery between the transports of one lock-step fleet."""

    def __init__(self, clock: VirtualClock, latency: float = 0.0005):
        self.clock, self.latency = clock, latency
        self.exact: dict[str, list[Ring]] = {}     # subscriptions to one key
        self.wild: list[tuple[str, Ring]] = []     # subscriptions with * or **
        self.watchers: list[tuple[str, Ring]] = []  # liveliness subscriptions
        self.tokens: dict[str, int] = {}
        self.queryables: list[tuple[str, object]] = []   # (key expression, () -> reply bytes or None)
        self.down = False        # a router restart: nothing is carried
        self.delivered = 0
        # taps(due, key, payload or None for a liveliness change, put): everything the bus
        # carries, as a recorder hears it (tests write it to a run's log)
        self.taps: list = []

    def transport(self) -> MemoryTransport:
        return MemoryTransport(self)

    def subscribe(self, expr: str, ring: Ring) -> None:
        if "*" in expr:
            self.wild.append((expr, ring))
        else:
            self.exact.setdefault(expr, []).append(ring)

    def put(self, key: str, payload: bytes, attachment: bytes | None = None) -> None:
        if self.down:
            return
        due = self.clock.now() + self.latency
        sample = Sample(key, payload, attachment)
        for tap in self.taps:
            tap(due, key, payload, True)
        for ring in self.exact.get(key, ()):
            ring.push(due, sample)
            self.delivered += 1
        for expr, ring in self.wild:
            if matches(expr, key):
                ring.push(due, sample)
                self.delivered += 1

    def _tell(self, key: str, put: bool) -> None:
        due = self.clock.now() + self.latency
        for tap in self.taps:
            tap(due, key, None, put)
        for expr, ring in self.watchers:
            if matches(expr, key):
                ring.push(due, Sample(key, b"", None, put))

    def declare_token(self, key: str) -> None:
        self.tokens[key] = self.tokens.get(key, 0) + 1
        if not self.down and self.tokens[key] == 1:
            self._tell(key, True)

    def undeclare_token(self, key: str) -> None:
        if self.tokens.get(key, 0) > 0:
            self.tokens[key] -= 1
            if not self.down and self.tokens[key] == 0:
                self._tell(key, False)

    def router(self, up: bool) -> None:
        """The router goes (every token with it) or comes back (every live token is heard again)."""
        if up == (not self.down):
            return
        if not up:
            for key, count in self.tokens.items():
                if count:
                    self._tell(key, False)
        self.down = not up
        if up:
            for key, count in self.tokens.items():
                if count:
                    self._tell(key, True)


class MemoryTransport:
    """dgvf.runtime.transport's calls on a Bus."""

    def __init__(self, bus: Bus):
        self.bus = bus

    def publisher(self, key: str, realtime: bool = False, express: bool = False, reliable: bool = False):
        return Publisher(self.bus, key)

    def ring(self, key_expr: str, size: int) -> Ring:
        ring = Ring(self.bus.clock, size)
        self.bus.subscribe(key_expr, ring)
        return ring

    def token(self, key: str) -> Token:
        return Token(self.bus, key)

    def liveliness(self, key_expr: str, size: int) -> Ring:
        ring = Ring(self.bus.clock, size)
        self.bus.watchers.append((key_expr, ring))
        for key, count in self.bus.tokens.items():   # history: the tokens already there
            if count and not self.bus.down and matches(key_expr, key):
                ring.push(self.bus.clock.now(), Sample(key, b"", None, True))
        return ring

    def queryable(self, key: str, answer) -> None:
        self.bus.queryables.append((key, answer))

    def query(self, key: str, timeout: float) -> list[bytes]:
        bus = self.bus
        if bus.down:
            return []
        return [reply for expr, answer in bus.queryables if matches(expr, key) and (reply := answer()) is not None]


class _Loop:
    """A process loop in the driver: woken at its deadlines unless paused or gone."""

    def __init__(self, name: str, proc):
        self.name, self.proc = name, proc
        self.paused = False
        self.gone = False


class Script:
    """Calls at given simulated times (a test's actions on a running fleet: a hostile put, a
    reconfiguration, a look at the state)."""

    def __init__(self, epoch: float, time_scale: float):
        self.epoch, self.scale = epoch, time_scale
        self.calls: list[tuple[float, int, object]] = []

    def at(self, t_sim: float, fn) -> None:
        heapq.heappush(self.calls, (self.epoch + t_sim / self.scale, len(self.calls), fn))

    def next_wake(self) -> float:
        return self.calls[0][0] if self.calls else float("inf")

    def wake(self) -> None:
        _, _, fn = heapq.heappop(self.calls)
        fn()


class Lockstep:
    """``dgvf run SCENARIO --set ...`` in one process: the agents, the target, the plant (if
    external) and the monitor on one virtual clock, and the launcher's part (the epoch, the fault
    schedule, the fleet's latest reconfiguration for agents that start later).

    ``latency``: wall seconds from a put to its delivery. ``recording``: a monitor.recording
    Recording to write the samples to, as the real monitor does. ``log_inputs``: the agents
    publish their input logs, as in a recorded run (agent/inputs.py); ``tap``: called with
    everything the bus carries (Bus.taps), from the first token on.
    """

    def __init__(self, scenario: str, overrides: list[str] = (), latency: float = 0.0005, recording=None,
                 log_inputs: bool = False, tap=None):
        overrides = list(overrides)
        self.scenario, self.log_inputs = scenario, log_inputs
        self.s = s = load(scenario, overrides)
        self.clock = clock = VirtualClock(WALL0)
        self.bus = Bus(clock, latency)
        if tap is not None:
            self.bus.taps.append(tap)
        self.epoch = WALL0 + START_DELAY
        self.loader = lambda extra: load(scenario, [*overrides, *extra])
        self.keys = keys = protocol.Keys(s.name)
        # the launcher's record of the latest reconfiguration, which a restarted agent asks for
        self.store = ConfigStore(scenario, s, overrides, 1.0)
        self.store.started(self.epoch)
        self.bus.transport().queryable(keys.config, lambda: self.store.reply)
        self._commands = self.bus.transport().ring(keys.command, 16)
        ws = windows(s.spec.faults)
        self._state_dir = tempfile.TemporaryDirectory(prefix="dgvf-lockstep-") \
            if any(w.kind == "kill" for w in ws) else None
        self.loops: dict[str, _Loop] = {}
        self._started: list[_Loop] = []
        self.logs: dict[str, list[str]] = {}   # what each loop said (a process's log), by name
        self.agents = [self._new_agent(i) for i in range(s.count)]
        self.target = self._add("target", Target(s, clock=clock)) if s.spec.target is not None else None
        self.plant = (self._add("plant", Plant(s, clock=clock, say=self._log("plant")))
                      if s.spec.plant.kind == "external" else None)
        self.monitor = Monitor(s, 1.0, self.loader, s.spec.duration, recording, clock, say=self._log("monitor"))
        self.monitor.attach(self.bus.transport())
        self.monitor.begin(self.epoch)
        self.script = Script(self.epoch, 1.0)
        self.events = self.bus.transport().publisher(keys.events, reliable=True)
        self.injector = Injector(ws, self, lambda ev: self.events.put(protocol.encode(ev)), self._log("launcher"),
                                 lambda t: self.bus.router(True), clock)
        self.history: list[dict] = []    # restarts, as the launcher's supervisor keeps them

    # --- the processes --------------------------------------------------------------------------

    def _add(self, name: str, proc, *begin):
        """Attach a loop to the bus and start it on the grid at the first tick not yet past."""
        proc.attach(self.bus.transport())
        proc.begin(self.epoch, *begin)
        loop = self.loops[name] = _Loop(name, proc)
        self._started.append(loop)
        return proc

    def _log(self, name: str):
        lines = self.logs.setdefault(name, [])
        return lambda text: lines.append(f"t = {self.t_sim():.3f}: {text}")

    def _new_agent(self, i: int, config: bool = False):
        """Agent i; a restart first asks the launcher for the fleet's latest reconfiguration, as
        agent.main.run does."""
        state = str(Path(self._state_dir.name) / f"agent-{i}.state") if self._state_dir else None
        agent = Agent(self.s, i, 1.0, state_file=state, loader=self.loader, clock=self.clock,
                      say=self._log(f"agent-{i}"), log_inputs=self.log_inputs)
        cfg = fleet_config(self.keys, self.bus.transport(), 0.0) if config else None
        return self._add(f"agent-{i}", agent, cfg)

    # the injector's view of the processes (what the launcher's Supervisor does with signals)
    def signal(self, name: str, sig: signal.Signals) -> bool:
        if name == "router":
            self.bus.router(False)
            return True
        loop = self.loops.get(name)
        if loop is None or loop.gone:
            return False
        if sig == signal.SIGKILL:
            loop.gone = True
            loop.proc.token.undeclare()   # the router notices the dead session's token at once
        elif sig in (signal.SIGSTOP, signal.SIGCONT):
            loop.paused = sig == signal.SIGSTOP
        return True

    def restart_now(self, name: str, why: str, t_sim: float):
        i = int(name.split("-")[1])
        self.agents[i] = self._new_agent(i, config=True)
        self.history.append({"t": round(t_sim, 3), "process": name, "event": "restarted", "why": why})
        return self.agents[i]

    def command(self, overrides: list[str], margin: float = 1.0) -> protocol.Reconfigure:
        """`dgvf command SCENARIO --set ...` now: the next reconfiguration, planned from the
        launcher's record as the commander plans it, put on the command key."""
        from dgvf.runtime.command import plan

        cfg = protocol.Validator().fleet_config(self.store.reply)
        msg = plan(self.scenario, self.s, cfg, overrides, self.t_sim(), margin)
        self.bus.transport().publisher(self.keys.command, reliable=True).put(protocol.encode(msg))
        return msg

    # --- the driver -----------------------------------------------------------------------------

    def t_sim(self) -> float:
        return self.clock.now() - self.epoch

    def run(self, until: float | None = None) -> dict:
        """Wake every loop at its deadlines until the monitor closes its last sample (or gives up
        by the clock), or until simulated time ``until``; returns the monitor's summary."""
        end = self.epoch + until if until is not None else float("inf")
        heap: list[tuple[float, int, _Loop]] = []
        count = 0
        monitor, script, injector = self.monitor, self.script, self.injector
        ticks = 0                          # the launcher's loop runs every 50 ms
        t_inject = WALL0
        while not monitor.done:
            for loop in self._started:   # loops started (or restarted) since the last wake
                count += 1
                heapq.heappush(heap, (loop.proc.next_wake(), count, loop))
            self._started.clear()
            t = min(heap[0][0] if heap else float("inf"), monitor.next_wake(), script.next_wake(), t_inject)
            if t > end:
                break
            self.clock.set(t)
            if t == t_inject:   # the launcher's loop (every 50 ms)
                injector.due(self.t_sim())
                if payloads := self._commands.payloads():
                    self.store.receive(payloads, self.t_sim())
                ticks += 1
                t_inject = WALL0 + ticks * LAUNCHER_POLL
            elif t == script.next_wake():
                script.wake()
            elif t == monitor.next_wake():
                monitor.wake()
            else:
                _, _, loop = heapq.heappop(heap)
                if loop.gone:
                    continue
                if loop.paused:   # SIGSTOP: looked at again when the launcher's loop next runs
                    count += 1
                    heapq.heappush(heap, (t_inject, count, loop))
                    continue
                loop.proc.wake()
                count += 1
                heapq.heappush(heap, (loop.proc.next_wake(), count, loop))
        state = monitor.finish(stopped=not monitor.done)
        summary = monitor.obs.summary(state)
        summary["processes"] = {"history": self.history}
        return summary
