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
from dgvf.core.scenario.build import Scenario
from dgvf.runtime import protocol
from dgvf.runtime.net import Stop, believable_epoch, open_session

from .observer import Observer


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
        msgs = obs.messages()
        lat = msgs["latency_ms"]
        path, coord = (last.path_max, last.coord_max) if last else (float("nan"), float("nan"))
        text = (f"t = {last.t if last else 0.0:7.2f} s  agents {len(obs.alive)}/{obs.s.count}  "
                f"path {path:.2e} m  coord {coord:.2e}  "
                f"msgs {msgs['received']} recv, {msgs['dropped_by_faults']} dropped, "
                f"latency p50 {lat['p50']} p99 {lat['p99']} ms")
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

    def __init__(self, session, key: str):
        self.session, self.key = session, key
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
            value = self.validator.epoch(reply.ok.payload.to_bytes())
            if believable_epoch(value, time.time()):
                return value
        return None


def run(s: Scenario, connect: list[str], record: str | None = None, summary: str | None = None,
        spawn: bool = False, serve: bool = False, until: float | None = None,
        parent_pid: int | None = None, status: bool = True, epoch: float | None = None,
        time_scale: float = 1.0, credentials=None, zenoh_config: str | None = None, loader=None) -> int:
    import zenoh
    from zenoh.handlers import RingChannel

    keys = protocol.Keys(s.name)
    obs = Observer(s, time_scale, loader)
    stop = Stop(parent_pid)
    recording = None
    if record or spawn or serve:
        from .recording import Recording

        if record:
            Path(record).parent.mkdir(parents=True, exist_ok=True)
        recording = Recording(s, record, spawn=spawn, serve=serve)
        if recording.url:
            # rerun-sdk's servers bind every interface and take no address: say so
            print(f"monitor: serving the recording on every interface (0.0.0.0), ports 9876 (gRPC) and "
                  f"9090 (web viewer): http://127.0.0.1:9090/?url={recording.url} from this host, "
                  f"or `rerun --connect {recording.url}`", file=sys.stderr, flush=True)
    session = open_session("client", connect, stop=stop, credentials=credentials, config_file=zenoh_config,
                           announce=lambda text: print(f"monitor: {text}", file=sys.stderr, flush=True))
    display = Status(status)
    state = "interrupted"
    try:
        # One bounded ring per robot and kind: a flood on one key costs only that key's messages.
        ring = max(16, 4 * round(s.spec.network.telemetry_hz / 20.0 + 1))
        states = [session.declare_subscriber(keys.state(i), RingChannel(ring)) for i in range(s.count)]
        stats = [session.declare_subscriber(keys.stats(i), RingChannel(4)) for i in range(s.count)]
        poses = None
        if s.spec.target is not None:
            poses = session.declare_subscriber(keys.pose(s.spec.target.name),
                                               RingChannel(max(64, round(s.spec.target.rate_hz / 10))))
        events = session.declare_subscriber(keys.events, RingChannel(256))
        commands = session.declare_subscriber(keys.command, RingChannel(16))
        alive = session.liveliness().declare_subscriber(keys.alive_all, RingChannel(1 << 12), history=True)
        asking = EpochQuery(session, keys.epoch) if epoch is None else None
        from dgvf.runtime.reconfig import fleet_config

        # a monitor started mid-run learns the formation the fleet runs (after subscribing to commands)
        config = fleet_config(keys, session, timeout=0.5)
        if config is not None and (text := obs.restore(config)) and recording:
            recording.event(obs.events[-1][0], text, "INFO")
        last_summary = time.monotonic()
        finished = False
        give_up = None
        gc.freeze()  # start-up objects never die
        while not stop.stopped and not finished:
            stop.wait_until(time.time() + 0.05)
            if epoch is None and (epoch := asking.poll()) is not None:
                print(f"monitor: epoch {epoch!r}", file=sys.stderr, flush=True)
            t_now = None
            if epoch is not None:
                t_now = (time.time() - epoch) * time_scale
                obs.start_clock(t_now)
                # --until also ends the run by the clock (plus a grace for telemetry in flight),
                # so a monitor whose agents are gone does not wait forever
                if until is not None and give_up is None:
                    give_up = epoch + until / time_scale + 3.0
            while (sample := alive.try_recv()) is not None:
                put = sample.kind == zenoh.SampleKind.PUT
                text = obs.liveliness(str(sample.key_expr), put)
                if recording and text:
                    recording.event(obs.latest_t, text, "INFO" if put else "WARN")
            while (sample := events.try_recv()) is not None:
                if (text := obs.add_event(sample.payload.to_bytes())) and recording:
                    recording.event(obs.events[-1][0], text, obs.events[-1][1])
            payloads = []
            while (sample := commands.try_recv()) is not None:
                payloads.append(sample.payload.to_bytes())
            if payloads and (text := obs.add_commands(payloads)):
                print(f"monitor: {text}", file=sys.stderr, flush=True)
                if recording:
                    recording.event(obs.events[-1][0], text, "INFO")
            if poses is not None:
                while (sample := poses.try_recv()) is not None:
                    obs.add_pose(sample.payload.to_bytes())
            for sub in stats:
                while (sample := sub.try_recv()) is not None:
                    obs.add_stats(sample.payload.to_bytes(), str(sample.key_expr))
            for sub in states:
                while (sample := sub.try_recv()) is not None:
                    if (text := obs.add_state(sample.payload.to_bytes(), str(sample.key_expr))) and recording:
                        recording.event(obs.latest_t, text, "INFO")
            for smp in obs.ready(t_now=t_now):
                if recording:
                    recording.sample(smp)
                if until is not None and smp.t >= until - 1e-9:
                    finished = True
            display.update(obs)
            if give_up is not None and not finished and time.time() > give_up:
                print(f"monitor: no telemetry for t = {until:g} s by its time; finishing", file=sys.stderr, flush=True)
                break
            if summary and time.monotonic() - last_summary > 1.0:
                write_summary(obs.summary("running"), summary)
                last_summary = time.monotonic()
        if finished:  # the end was reached; by the whole fleet?
            state = "completed" if obs.last is not None and obs.last.complete else "failed"
            if state == "failed":
                missing = sorted(set(range(s.count)) - set(obs.last.states))
                print(f"monitor: t = {until:g} s reached, but {len(missing)} of {s.count} robots did not "
                      f"report at the end ({', '.join(map(str, missing[:20]))})", file=sys.stderr, flush=True)
        elif not stop.stopped:
            state = "failed"   # gave up: no telemetry by the end
        for smp in obs.ready(final=True):
            if recording:
                recording.sample(smp)
        if summary:
            write_summary(obs.summary(state), summary)
        return 0 if state == "completed" else 1
    finally:
        display.close()
        if recording is not None:
            recording.close()
        session.close()
