"""`dgvf monitor --scenario S`: observe a running swarm, record it, write its summary.

An observer only: it subscribes to telemetry, statistics, the target's pose and liveliness,
and never publishes anything an agent listens to, so it can be killed and started again
mid-run without disturbing the swarm. All subscriptions are polled from this loop (no
callbacks, which would each take the GIL per message).
"""

from __future__ import annotations

import gc
import sys
import time
from pathlib import Path

from dgvf.core.metrics import write_summary
from dgvf.core.scenario import Scenario
from dgvf.runtime import protocol, signing
from dgvf.runtime.clock import WALL
from dgvf.runtime.net import Stop, believable_epoch, open_session
from dgvf.runtime.transport import ZenohTransport

from .observer import Observer
from .reports import message_report


class Status:
    """A live line on a terminal (rich), a line every 5 s otherwise."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self._live = None
        self._last = 0.0

    def update(self, obs: Observer) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last < (0.5 if self.tty else 5.0):
            return
        self._last = now
        last = obs.last
        msgs = message_report(obs.s, obs.stats, obs.validator.rejected)
        lat = msgs["latency_ms"]
        path, coord = (last.path_max, last.coord_max) if last else (float("nan"), float("nan"))
        text = (f"t = {last.t if last else 0.0:7.2f} s  agents {len(obs.alive)}/{obs.s.count}  "
                f"path {path:.2e} m  coord {coord:.2e}  "
                f"msgs {msgs['received']} recv, {msgs['dropped_by_faults']} dropped, "
                f"latency p50 {lat['p50']} p99 {lat['p99']} ms")
        if obs.plant is not None:
            collisions = sum(c[2] for c in obs.plant.collisions)
            text += f"  plant {obs.plant.real_time_factor:.1f}x real time, {collisions} collisions"
        if self.tty:
            if self._live is None:
                from rich.live import Live

                self._live = Live(text, refresh_per_second=2, transient=True)
                self._live.start()
            self._live.update(text)
        else:
            print(f"monitor: {text}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self._live is not None:
            self._live.stop()


class EpochQuery:
    """Asks the launcher for the epoch without blocking the loop (a query every half second)."""

    def __init__(self, session, keys: protocol.Keys, run_key: bytes | None = None):
        self.session, self.key, self.swarm, self.run_key = session, keys.epoch, keys.swarm, run_key
        self.replies = None
        self.asked = 0.0
        self.validator = protocol.Validator()

    def poll(self) -> float | None:
        import zenoh

        now = time.monotonic()
        if self.replies is None and now - self.asked > 0.5:
            self.asked = now
            self.replies = self.session.get(self.key, timeout=0.5)
        if self.replies is None:
            return None
        try:
            reply = self.replies.try_recv()
        except zenoh.ZError:  # no queryable answered in time: ask again
            self.replies = None
            return None
        if reply is not None and reply.ok is not None:
            value = self.validator.epoch(reply.ok.payload.to_bytes(), self.run_key, self.swarm)
            if believable_epoch(value, time.time()):
                return value
        return None


def say(text: str) -> None:
    print(f"monitor: {text}", file=sys.stderr, flush=True)


class Monitor:
    """The monitor's loop: ``attach`` to a transport, ``begin`` once the epoch is known, then
    ``wake`` at every ``next_wake`` (every ``poll`` wall seconds) until ``done``.

    Each wake takes what arrived (liveliness, events, reconfigurations, the target's poses,
    statistics, telemetry), closes the samples that are ready, records them, and ends the run
    when the sample at ``until`` is closed, or when the clock is past it by a grace and no
    telemetry came (a fleet that is gone must not keep the monitor waiting)."""

    def __init__(self, s: Scenario, time_scale: float = 1.0, loader=None, until: float | None = None,
                 recording=None, clock=WALL, poll: float = 0.05, say=say, run_key: bytes | None = None):
        self.s, self.time_scale, self.until, self.clock, self.poll = s, time_scale, until, clock, poll
        self.say = say
        self.obs = Observer(s, time_scale, loader, clock, run_key)
        self.recording = recording
        self.epoch: float | None = None
        self.finished = False     # the sample at `until` was closed
        self.gave_up = False      # the clock passed `until` (and a grace) without it
        self._next = clock.now()

    def attach(self, net) -> None:
        s, keys = self.s, protocol.Keys(self.s.name)
        # One bounded ring per robot and kind: a flood on one key costs only that key's messages.
        ring = max(16, 4 * round(s.spec.network.telemetry_hz / 20.0 + 1))
        self.states = [net.ring(keys.state(i), ring) for i in range(s.count)]
        self.stats = [net.ring(keys.stats(i), 4) for i in range(s.count)]
        self.poses = None
        if s.spec.target is not None:
            self.poses = net.ring(keys.pose(s.spec.target.name), max(64, round(s.spec.target.rate_hz / 10)))
        self.events = net.ring(keys.events, 256)
        self.commands = net.ring(keys.command, 16)
        self.plant = net.ring(keys.plant_status, 16) if s.spec.plant.kind == "external" else None
        self.alive = net.liveliness(keys.alive_all, 1 << 12)
        # subscribed: the launcher starts the run once this token (and every agent's) is up
        self.token = net.token(keys.alive("monitor", "monitor"))

    def restore(self, config: protocol.FleetConfig | None) -> None:
        """A monitor started mid-run learns the formation the fleet runs (after subscribing to commands)."""
        if config is not None and (text := self.obs.restore(config)) and self.recording:
            self.recording.event(self.obs.events[-1][0], text, "INFO")

    def begin(self, epoch: float) -> None:
        self.epoch = epoch

    @property
    def done(self) -> bool:
        return self.finished or self.gave_up

    def next_wake(self) -> float:
        return self._next

    def wake(self) -> None:
        obs, rec, until = self.obs, self.recording, self.until
        now = self.clock.now()
        self._next = now + self.poll
        t_now = None
        if self.epoch is not None:
            t_now = (now - self.epoch) * self.time_scale
            obs.start_clock(t_now)
        for smp in self.alive.samples():
            text = obs.liveliness(smp.key, smp.put)
            if rec and text:
                rec.event(obs.latest_t, text, "INFO" if smp.put else "WARN")
        for payload in self.events.payloads():
            if (text := obs.add_event(payload)) and rec:
                rec.event(obs.events[-1][0], text, obs.events[-1][1])
        payloads = self.commands.payloads()
        if payloads and (text := obs.add_commands(payloads)):
            self.say(text)
            if rec:
                rec.event(obs.events[-1][0], text, "INFO")
        if self.poses is not None:
            for payload in self.poses.payloads():
                obs.add_pose(payload)
        for ring in self.stats:
            for smp in ring.samples():
                obs.add_stats(smp.payload, smp.key)
        if self.plant is not None:
            for payload in self.plant.payloads():
                if (status := obs.add_plant_status(payload)) is not None and rec:
                    rec.plant(status)
        for ring in self.states:
            for smp in ring.samples():
                if (text := obs.add_state(smp.payload, smp.key)) and rec:
                    rec.event(obs.latest_t, text, "INFO")
        for smp in obs.ready(t_now=t_now):
            if rec:
                rec.sample(smp)
            if until is not None and smp.t >= until - 1e-9:
                self.finished = True
        # --until also ends the run by the clock (plus a grace for telemetry in flight), so a
        # monitor whose agents are gone does not wait forever
        if (until is not None and self.epoch is not None and not self.finished
                and now > self.epoch + until / self.time_scale + 3.0):
            self.say(f"no telemetry for t = {until:g} s by its time; finishing")
            self.gave_up = True

    def finish(self, stopped: bool) -> str:
        """The run's status; the last samples closed and recorded."""
        obs, s = self.obs, self.s
        state = "interrupted"
        if self.finished:  # the end was reached; by the whole fleet?
            state = "completed" if obs.last is not None and obs.last.complete else "failed"
            if state == "failed":
                missing = sorted(set(range(s.count)) - set(obs.last.states))
                self.say(f"t = {self.until:g} s reached, but {len(missing)} of {s.count} robots did not "
                    f"report at the end ({', '.join(map(str, missing[:20]))})")
            holding = sorted(i for i, st in obs.last.states.items() if st.holding) if obs.last else []
            if state == "completed" and holding:
                # a robot whose loop guard refuses its steps is not doing what the scenario says
                state = "failed"
                self.say(f"t = {self.until:g} s reached, but robots {', '.join(map(str, holding[:20]))} were "
                         "holding their last good state at the end: their loop guard refused the steps "
                         "(messages.guard_events; each agent's log says why)")
            if state == "completed" and (why := obs.plant_failed):
                # robots in slow motion, or thrown back to their start: no number of this run is true
                state = "failed"
                self.say(f"t = {self.until:g} s reached, but {why}")
        elif not stopped:
            state = "failed"   # gave up: no telemetry by the end
        for smp in obs.ready(final=True):
            if self.recording:
                self.recording.sample(smp)
        return state


def run(s: Scenario, connect: list[str], record: str | None = None, summary: str | None = None,
        spawn: bool = False, serve: bool = False, until: float | None = None,
        parent_pid: int | None = None, status: bool = True, epoch: float | None = None,
        time_scale: float = 1.0, credentials=None, zenoh_config: str | None = None, loader=None) -> int:
    stop = Stop(parent_pid)
    recording = None
    if record or spawn or serve:
        from .recording import Recording

        if record:
            Path(record).parent.mkdir(parents=True, exist_ok=True)
        recording = Recording(s, record, spawn=spawn, serve=serve)
        if recording.url:
            # rerun-sdk's servers bind every interface and take no address: say so
            say(f"serving the recording on every interface (0.0.0.0), ports 9876 (gRPC) and "
                f"9090 (web viewer): http://127.0.0.1:9090/?url={recording.url} from this host, "
                f"or `rerun --connect {recording.url}`")
    run_key = signing.run_key()
    monitor = Monitor(s, time_scale, loader, until, recording, run_key=run_key)
    session = open_session("client", connect, stop=stop, credentials=credentials, config_file=zenoh_config,
                           announce=say)
    display = Status(status)
    state = "interrupted"
    try:
        net = ZenohTransport(session)
        monitor.attach(net)
        asking = EpochQuery(session, protocol.Keys(s.name), run_key) if epoch is None else None
        if epoch is not None:
            monitor.begin(epoch)
        from dgvf.runtime.reconfig import fleet_config

        monitor.restore(fleet_config(protocol.Keys(s.name), net, timeout=0.5))
        last_summary = time.monotonic()
        gc.freeze()  # start-up objects never die
        while not monitor.done and monitor.clock.sleep_until(monitor.next_wake(), stop):
            if monitor.epoch is None and (found := asking.poll()) is not None:
                say(f"epoch {found!r}")
                monitor.begin(found)
            monitor.wake()
            display.update(monitor.obs)
            if summary and time.monotonic() - last_summary > 1.0:
                write_summary(monitor.obs.summary("running"), summary)
                last_summary = time.monotonic()
        state = monitor.finish(stop.stopped)
        if summary:
            write_summary(monitor.obs.summary(state), summary)
        return 0 if state == "completed" else 1
    finally:
        display.close()
        if recording is not None:
            recording.close()
        session.close()
