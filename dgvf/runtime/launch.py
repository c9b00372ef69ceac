"""`dgvf run SCENARIO`: the router, the target, one agent per robot and the monitor, each its own
OS process, for the scenario's duration; then everything is stopped and the summary printed.

Children are started before this process opens its own Zenoh session (a fork after opening one
hangs the child) and stopped by their pids (dgvf.runtime.supervisor): no process outlives a run
that returns, is interrupted, or loses a child. The start is a barrier: agents ask for the shared
epoch, which this process answers once every agent's liveliness token is up, and the monitor's
(so that it sees the run from its first sample). During the run it
executes the schedule's process faults (dgvf.runtime.injector), restarts dead agents if asked
to, and shows progress from the monitor's summary, which the monitor rewrites every second.

It also keeps the fleet's latest live reconfiguration (`dgvf command`, dgvf.runtime.command):
it hears ``command``, admits what the agents admit, and answers ``config`` with the latest, the
run's own overrides and the clock, so a commander and a process started later agree with the fleet.

With ``router`` it uses an existing router (zenohd on a site, say) instead of starting one;
with ``credentials`` (or ``secure``, which makes them) every process presents its own
certificate and the router enforces the scenario's access control (dgvf.runtime.security).

The result is honest (dgvf.runtime.outcome): the summary says whether the run completed, was
interrupted or failed, which processes died and when, and the exit status is non-zero unless it
completed. ``Launcher`` has one method per phase, so each can be driven on its own.
"""

from __future__ import annotations

import os
import socket
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

from dgvf.core.scenario import load
from dgvf.runtime import protocol, signing
from dgvf.runtime.argtypes import fleet_of_processes, physics_installed, plant_overrides
from dgvf.runtime.net import Stop, free_port, open_session
from dgvf.runtime.outcome import EXIT_FAILED, EXIT_INTERRUPTED, LiveStatus, finish, say
from dgvf.runtime.schedule import windows
from dgvf.runtime.supervisor import Supervisor

RUN_ID_ENV = "DGVF_RUN_ID"
#: wall seconds between two rounds of the launcher's loop (faults, commands, deaths, progress)
POLL = 0.05


def wait_for_port(port: int, timeout: float, alive) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not alive():
            return False
        with socket.socket() as sock:
            sock.settimeout(0.2)
            if sock.connect_ex(("127.0.0.1", port)) == 0:
                return True
        time.sleep(0.05)
    return False


def fault_overrides(delay_ms, jitter_ms, loss_pct) -> list[str]:
    out = []
    if delay_ms is not None or jitter_ms is not None:
        out.append(f"faults.delay={{time_ms = {delay_ms or 0.0}, jitter_ms = {jitter_ms or 0.0}}}")
    if loss_pct is not None:
        out.append(f"faults.loss={{percent = {loss_pct}}}")
    return out


@dataclass
class RunOptions:
    """`dgvf run`'s options (dgvf/runtime/cli.py), as given."""

    duration: float | None = None
    time_scale: float = 1.0
    record: str | None = None
    summary: str | None = None
    out_dir: str | None = None
    delay_ms: float | None = None
    jitter_ms: float | None = None
    loss_pct: float | None = None
    start_timeout: float | None = None
    router: str | None = None          # an existing router to use (none is started)
    credentials: str | None = None     # existing credentials; or `secure`: make them
    secure: bool = False
    restart: str = "never"             # or "on-failure"
    zenoh_config: str | None = None
    plant: str | None = None           # plant.kind, if given
    agent_start: str = "fork"          # or "exec"
    mcap: str | None = None            # the message log (default OUT/run.mcap)
    no_mcap: bool = False              # no message log


class Launcher:
    """`dgvf run`, one method per phase: ``plan`` (the scenario, the output, the credentials and
    the endpoint: nothing starts), ``start_children``, ``connect`` (the launcher's own session:
    the start signal, the fleet's config, events), ``wait_for_agents`` (the start barrier),
    ``start`` (the epoch), ``supervise`` (the fault schedule, reconfigurations, deaths, progress,
    until the monitor is done), ``stop`` and ``finish`` (the honest summary and exit status)."""

    def __init__(self, scenario: str, overrides: list[str], options: RunOptions):
        self.scenario, self.options = scenario, options
        self.overrides = list(overrides) + fault_overrides(options.delay_ms, options.jitter_ms, options.loss_pct)
        self.overrides += plant_overrides(options.plant)
        if options.duration is not None:
            self.overrides.append(f"duration={float(options.duration)}")
        self.epoch: float | None = None
        # this run's key: its children get it in their environment and believe only the start
        # signal and the events tagged under it (dgvf.runtime.signing)
        self.run_key = bytes.fromhex(signing.new_key())
        self.interrupted = False
        self.up: set[int] = set()            # agents whose liveliness token is there
        self.sup: Supervisor | None = None
        self.session = self.net = self.injector = self.status = None

    # --- plan: everything that can be refused is refused here, before any process starts -------

    def plan(self) -> None:
        from dgvf.core.scenario.check import analyse
        from dgvf.runtime import security
        from dgvf.runtime.security import Credentials

        o = self.options
        self.s = s = load(self.scenario, self.overrides)  # validated (and expressions cached) first
        fleet_of_processes(s)
        physics_installed(s)
        self.windows = windows(s.spec.faults)
        if o.router is not None and any(w.kind == "router_restart" for w in self.windows):
            raise SystemExit("error: the scenario restarts the router (faults.schedule), which needs "
                             "`dgvf run` to start its own router: drop --router")
        for w in analyse(s).warnings:
            say(f"warning: {w}")
        out = Path(o.out_dir or f"out/{s.name}-{time.strftime('%Y%m%d-%H%M%S')}")
        self.logs = out / "logs"
        self.logs.mkdir(parents=True, exist_ok=True)
        self.record = o.record or str(out / "recording.rrd")
        self.mcap = None if o.no_mcap else (o.mcap or str(out / "run.mcap"))
        self.summary_path = Path(o.summary or out / "summary.json")
        self.summary_path.unlink(missing_ok=True)
        self.state_dir = out / "state"
        for old in self.state_dir.glob("*.state"):  # records of an earlier run in this directory
            old.unlink()
        creds = Path(o.credentials) if o.credentials is not None else (out / "credentials" if o.secure else None)
        scheme = "tls" if creds is not None else "tcp"
        if o.router is not None:
            self.endpoint, self.listen, self.port = o.router, None, None
        else:
            self.port = free_port()
            self.listen = f"{scheme}/127.0.0.1:{self.port}"
            self.endpoint = f"{scheme}/localhost:{self.port}" if creds is not None else self.listen
        if creds is not None and o.credentials is None:
            security.make(s, creds, ["localhost", "127.0.0.1"], [self.listen])
            say(f"credentials and the router's access control in {creds}")
        self.creds = creds
        self.launcher_creds = Credentials(creds, "launcher") if creds is not None else None

    def child_args(self) -> list[str]:
        """What every child is given: the router, the clock, the credentials, the overrides."""
        o = self.options
        common = ["--connect", self.endpoint, "--time-scale", repr(o.time_scale), "--exit-with-parent",
                  str(os.getpid())]
        if self.creds is not None:
            common += ["--credentials", str(self.creds)]
        if o.zenoh_config:
            common += ["--zenoh-config", o.zenoh_config]
        for v in self.overrides:
            common += ["--set", v]
        return common

    # --- the processes ---------------------------------------------------------------------------

    def start_router(self) -> bool:
        args = ["router", "--listen", self.listen, "--exit-with-parent", str(os.getpid())]
        if self.creds is not None:
            args += ["--config", str(self.creds / "router.json5")]
        child = self.sup.spawn("router", args)
        if not wait_for_port(self.port, 20.0, lambda: child.running):
            say(f"the router did not start (see {child.log})")
            return False
        return True

    def start_children(self) -> bool:
        """The router (unless one is given), the monitor, the target, the plant and the agents,
        all before this process opens a Zenoh session (a fork after one hangs the child)."""
        s, o = self.s, self.options
        # Every child carries the run's id in its environment (inherited if set: tests use it to
        # find every process of a run), and the run key.
        env = dict(os.environ, **{RUN_ID_ENV: os.environ.get(RUN_ID_ENV) or uuid.uuid4().hex,
                                  signing.RUN_KEY_ENV: self.run_key.hex()})
        self.sup = Supervisor(self.logs, env, o.restart, fork_agents=o.agent_start == "fork",
                              preload=(self.scenario, self.overrides))
        if o.router is None and not self.start_router():
            return False
        common = self.child_args()
        self.monitor = self.sup.spawn("monitor", ["monitor", "--scenario", self.scenario, *common, "--record",
                                                  self.record, "--summary", str(self.summary_path), "--until",
                                                  repr(s.spec.duration), "--no-status"])
        if s.spec.target is not None:
            self.sup.spawn("target", ["target", "--scenario", self.scenario, *common], restartable=True)
        if s.spec.plant.kind == "external":  # the robots' stand-in hardware and motion capture
            self.sup.spawn("plant", ["plant", "--scenario", self.scenario, *common], restartable=True)
        if self.mcap is not None:   # every message, and the agents say which ones each tick took
            self.sup.spawn("recorder", ["record", "--scenario", self.scenario, *common, "--out", self.mcap])
        logging = ["--log-inputs"] if self.mcap is not None else []
        for i in range(s.count):
            self.sup.spawn(f"agent-{i}", ["agent", "--scenario", self.scenario, "--id", str(i), *common,
                                          "--state-file", str(self.state_dir / f"agent-{i}.state"), *logging],
                           restartable=True)
        say(f"{s.count} agents, router at {self.endpoint}{' (started here)' if o.router is None else ''}, "
            f"logs in {self.logs}")
        return True

    # --- the launcher's own session --------------------------------------------------------------

    def connect(self) -> None:
        """The start signal (answered once every agent is up), the fleet's latest reconfiguration
        for a commander and for processes that start later, the events publisher."""
        from dgvf.runtime.command import ConfigStore
        from dgvf.runtime.transport import ZenohTransport

        keys = protocol.Keys(self.s.name)
        self.session = open_session("client", [self.endpoint], credentials=self.launcher_creds,
                                    config_file=self.options.zenoh_config)
        self.net = net = ZenohTransport(self.session)
        self._epoch_reply = None   # what the queryable answers (the callback runs on Zenoh's thread)
        self._queryables = [net.queryable(keys.epoch, lambda: self._epoch_reply)]
        self.store = ConfigStore(self.scenario, self.s, self.overrides, self.options.time_scale)
        if (why := protocol.overrides_problem(list(self.overrides))) is not None:
            # the fleet's config could not be decoded: say so now rather than at `dgvf command`
            say(f"this run's own overrides cannot be sent to late starters ({why}); "
                f"`dgvf command` will not reach this fleet")
        self._queryables.append(net.queryable(keys.config, lambda: self.store.reply))
        self.commands = net.ring(keys.command, 16)
        self.events = net.publisher(keys.events, reliable=True)
        self.alive = net.liveliness(f"dgvf/{self.s.name}/alive/agent/*", 1 << 14)
        # the processes the start waits for besides the agents: the monitor, `dgvf plant` when it
        # moves the robots (a physics world takes a second or two to build), the recorder
        helpers = ["monitor"]
        if self.s.spec.plant.kind == "external":
            helpers.append("plant")
        if self.mcap is not None:
            helpers.append("recorder")
        self.helpers = {name: net.liveliness(keys.alive(name, name), 16) for name in helpers}
        self.helpers_up = dict.fromkeys(helpers, False)

    def follow_liveliness(self) -> None:
        for smp in self.alive.samples():
            i = protocol.Keys.agent_id(smp.key)
            if i is not None:
                (self.up.add if smp.put else self.up.discard)(i)
        for name, ring in self.helpers.items():
            for smp in ring.samples():
                self.helpers_up[name] = smp.put

    def follow_commands(self) -> None:
        payloads = self.commands.payloads()
        if payloads:
            msg = self.store.receive(payloads, self.t_sim())
            if msg is not None:
                say(f"reconfiguration {msg.seq} at t = {msg.t_apply:.3f} s: {' '.join(msg.overrides)}")
            elif self.store.reconfig.last_problem:
                say(f"refused a reconfiguration: {self.store.reconfig.last_problem}")

    def t_sim(self) -> float:
        return (time.time() - self.epoch) * self.options.time_scale if self.epoch is not None else 0.0

    # --- the start barrier, the start, the run ---------------------------------------------------

    def wait_for_agents(self, stop: Stop) -> bool:
        """Until every agent's liveliness token is up, the plant's (external plants), the recorder's
        and the monitor's, so that they see the run from its first message (False: stopped, or not
        all came up in time)."""
        s = self.s
        limit = self.options.start_timeout if self.options.start_timeout is not None else 30.0 + 0.5 * s.count
        deadline = time.monotonic() + limit
        while len(self.up) < s.count or not all(self.helpers_up.values()):
            if stop.stopped:
                self.interrupted = True
                return False
            self.follow_liveliness()
            for _, text in self.sup.watch(0.0):
                say(f"{text} (before the start)")
            if time.monotonic() > deadline:
                missing = sorted(set(range(s.count)) - self.up)
                if missing:
                    say(f"agents {missing[:20]} did not come up within {limit:.0f} s; stopping")
                else:
                    late = next(name for name, up in self.helpers_up.items() if not up)
                    say(f"the {late} did not come up within {limit:.0f} s (see {self.logs / (late + '.log')}); "
                        "stopping")
                return False
            time.sleep(0.05)
        return True

    def start(self) -> None:
        """The epoch half a second from now: every process ticks on the grid from there."""
        from dgvf.runtime.injector import Injector

        self.epoch = time.time() + 0.5
        self._epoch_reply = signing.epoch_reply(self.epoch, self.s.name, self.run_key)
        self.store.started(self.epoch)
        say(f"all {self.s.count} agents up; start (sim time runs {self.options.time_scale:g}x wall time "
            f"for {self.s.spec.duration:g} s)")

        def respawn_router(t: float) -> None:
            self.start_router()
            self.sup.history.append({"t": round(t, 3), "process": "router", "event": "restarted",
                                     "why": "scheduled", "pid": self.sup.get("router").pid})

        def publish(event: protocol.Event) -> None:
            self.events.put(protocol.encode(protocol.signed_event(event, self.s.name, self.run_key)))

        self.injector = Injector(self.windows, self.sup, publish, say, respawn_router)
        self.status = LiveStatus(self.summary_path, self.s.spec.duration) if sys.stderr.isatty() else None

    def supervise(self, stop: Stop) -> None:
        """Until the monitor is done: the schedule's process faults, the fleet's reconfigurations,
        deaths (and restarts), progress."""
        end = self.epoch + self.s.spec.duration / self.options.time_scale
        while self.monitor.running:
            if stop.stopped:
                self.interrupted = True
                return
            self.injector.due(self.t_sim())
            self.follow_liveliness()
            self.follow_commands()
            for _, text in self.sup.watch(self.t_sim()):
                if self.status is not None:
                    self.status.close()
                say(text)
            if self.status is not None:
                self.status.update(self.t_sim(), len(self.up), self.s.count)
            if time.time() > end + 20.0:
                say("the monitor did not finish within 20 s of the end; stopping it")
                return
            time.sleep(POLL)

    def stop(self) -> None:
        """The monitor first (it writes the summary on SIGTERM), agents and target next, the router
        last; which robots were still running is kept for the summary."""
        if self.status is not None:
            self.status.close()
        sup = self.sup
        if sup is None:
            self.robots_alive = set()
            return
        sup.stop(["monitor"], grace=15.0)
        self.robots_alive = {n for n, c in sup.children.items() if n.startswith("agent-") and c.running}
        sup.stop([n for n in sup.children if n not in ("monitor", "recorder", "router")], grace=5.0)
        sup.stop(["recorder"], grace=15.0)   # after the others: their last messages are in the log
        if self.session is not None:
            self.session.close()
        sup.stop(["router"], grace=5.0)
        sup.close()

    def run(self) -> int:
        self.plan()
        stop = Stop()
        try:
            if not self.start_children():
                return EXIT_FAILED
            self.connect()
            if not self.wait_for_agents(stop):
                return EXIT_INTERRUPTED if self.interrupted else EXIT_FAILED
            self.start()
            self.supervise(stop)
        finally:
            self.stop()
        # what the schedule planned before the end that the run ended without (a monitor on another
        # clock ends it early); the last round of the loop may fall just before the end
        not_executed = (self.injector.not_executed(self.s.spec.duration - 2 * POLL * self.options.time_scale)
                        if self.injector else [])
        return finish(self.s, self.summary_path, self.record, self.mcap, self.logs, self.sup,
                      self.injector.done if self.injector else [], self.robots_alive, self.interrupted,
                      not_executed)


def run(scenario: str, overrides: list[str], options: RunOptions | None = None) -> int:
    """`dgvf run SCENARIO --set ...`: exit 0 if it completed, 1 if it failed, 130 if interrupted."""
    return Launcher(scenario, overrides, options or RunOptions()).run()


