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

from dgvf.runtime import protocol
from dgvf.core.metrics import write_summary
from dgvf.runtime.net import Stop, open_session
from dgvf.core.scenario.build import Scenario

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
        text = (f"t = {last.t if last else 0.0:7.2f} s  agents {len(obs.alive)}/{obs.s.count}  "
                f"path {last.path_max if last else float('nan'):.2e} m  coord {last.coord_max if last else float('nan'):.2e}  "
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


def run(s: Scenario, connect: list[str], record: str | None = None, summary: str | None = None,
        spawn: bool = False, serve: bool = False, until: float | None = None,
        parent_pid: int | None = None, status: bool = True, epoch: float | None = None,
        time_scale: float = 1.0) -> int:
    import zenoh
    from zenoh.handlers import FifoChannel

    keys = protocol.Keys(s.name)
    obs = Observer(s)
    stop = Stop(parent_pid)
    recording = None
    if record or spawn or serve:
        from .recording import Recording

        if record:
            Path(record).parent.mkdir(parents=True, exist_ok=True)
        recording = Recording(s, record, spawn=spawn, serve=serve)
        if recording.url:
            print(f"monitor: web viewer at http://127.0.0.1:9090/?url={recording.url} "
                  f"(or `rerun --connect {recording.url}`)", file=sys.stderr, flush=True)
    session = open_session("client", connect, stop=stop)
    display = Status(status)
    try:
        states = session.declare_subscriber(f"dgvf/{s.name}/agent/*/state", FifoChannel(1 << 16))
        stats = session.declare_subscriber(f"dgvf/{s.name}/agent/*/stats", FifoChannel(1 << 14))
        poses = None
        if s.spec.target is not None:
            poses = session.declare_subscriber(keys.pose(s.spec.target.name), FifoChannel(1 << 15))
        alive = session.liveliness().declare_subscriber(keys.alive_all, FifoChannel(1 << 12), history=True)
        last_summary = time.monotonic()
        finished = False
        # With the epoch known, --until also ends the run by the wall clock (plus a grace for
        # telemetry in flight), so a monitor whose agents are gone does not wait forever.
        give_up = None if epoch is None or until is None else epoch + until / time_scale + 3.0
        gc.freeze()  # start-up objects never die
        while not stop.stopped and not finished:
            stop.wait_until(time.time() + 0.05)
            while (sample := alive.try_recv()) is not None:
                text = obs.liveliness(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)
                if recording and text:
                    recording.event(obs.latest_t, text, "INFO" if sample.kind == zenoh.SampleKind.PUT else "WARN")
            if poses is not None:
                while (sample := poses.try_recv()) is not None:
                    obs.add_pose(sample.payload.to_bytes())
            while (sample := stats.try_recv()) is not None:
                obs.add_stats(sample.payload.to_bytes(), str(sample.key_expr))
            while (sample := states.try_recv()) is not None:
                obs.add_state(sample.payload.to_bytes(), str(sample.key_expr))
            for smp in obs.ready():
                if recording:
                    recording.sample(smp)
                if until is not None and smp.t >= until - 1e-9:
                    finished = True
            display.update(obs)
            if give_up is not None and not finished and time.time() > give_up:
                print(f"monitor: no telemetry for t = {until:g} s by its time; finishing", file=sys.stderr, flush=True)
                break
            if summary and time.monotonic() - last_summary > 5.0:
                write_summary(obs.summary(), summary)
                last_summary = time.monotonic()
        if not finished:
            for smp in obs.ready(final=True):
                if recording:
                    recording.sample(smp)
        result = obs.summary()
        if summary:
            write_summary(result, summary)
        return 0
    finally:
        display.close()
        if recording is not None:
            recording.close()
        session.close()
