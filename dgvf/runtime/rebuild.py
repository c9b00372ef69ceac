"""`dgvf monitor --from RUN.mcap --record out.rrd --summary out.json`: the monitor again, on a log.

The monitor's own loop (monitor.main.Monitor), on a virtual clock, attached to the in-memory bus
of dgvf.runtime.lockstep: each recorded message is put on the bus at the time the recorder
received it, liveliness tokens come and go when they did, and the monitor wakes every 50 ms of
the recorded wall time as it did live. So the recording has the live one's blueprint and the
summary the live one's numbers, from what was on the wire (the recorder heard each message a
little earlier or later than the live monitor did, so a sample the live monitor closed by its
timeout may close here with one more robot in it, or one fewer).

The events' tags are not checked: the run's key is not in the log (it lives only as long as
the run).
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

from dgvf.core.metrics import write_summary
from dgvf.recorder.log import LogError, RunLog
from dgvf.runtime.clock import VirtualClock
from dgvf.runtime.lockstep import Bus

GRACE = 5.0   # s of recorded wall time after the log's end for the monitor to finish


def say(text: str) -> None:
    print(f"monitor: {text}", file=sys.stderr, flush=True)


def rebuild_summary(log: RunLog, recording=None, say=say) -> dict:
    """The monitor's summary of a logged run (its samples written to ``recording``)."""
    from dgvf.monitor.main import Monitor

    if log.epoch is None:
        raise LogError(f"{log.path}: the run never started (no epoch in the log)")
    s = log.scenario()
    messages = iter(log.messages())
    first = next(messages, None)
    if first is None:
        raise LogError(f"{log.path}: no messages")
    clock = VirtualClock(min(first.recv, log.epoch))
    bus = Bus(clock, latency=0.0)
    monitor = Monitor(s, log.time_scale, log.loader(), s.spec.duration, recording, clock, say=say)
    monitor.attach(bus.transport())
    monitor.begin(log.epoch)
    monitor.restore(log.fleet_config())
    up: set[str] = set()   # liveliness as a token's holder sees it (a token heard twice is one token)

    def wake_until(t: float) -> None:
        while not monitor.done and monitor.next_wake() <= t:
            clock.set(max(clock.now(), monitor.next_wake()))
            monitor.wake()

    last = first.recv
    for rec in itertools.chain([first], messages):
        wake_until(rec.recv)
        if monitor.done:
            break
        clock.set(max(clock.now(), rec.recv))
        last = rec.recv
        if rec.payload is not None:
            bus.put(rec.key, rec.payload)
        elif rec.put and rec.key not in up:
            up.add(rec.key)
            bus.declare_token(rec.key)
        elif not rec.put and rec.key in up:
            up.discard(rec.key)
            bus.undeclare_token(rec.key)
    wake_until(last + GRACE)
    state = monitor.finish(stopped=False)
    return monitor.obs.summary(state)


def rebuild(path: str, record: str | None = None, summary: str | None = None, spawn: bool = False,
            serve: bool = False) -> int:
    try:
        log = RunLog(path)
        recording = None
        if record or spawn or serve:
            from dgvf.monitor.recording import Recording

            if record:
                Path(record).parent.mkdir(parents=True, exist_ok=True)
            recording = Recording(log.scenario(), record, spawn=spawn, serve=serve)
        try:
            result = rebuild_summary(log, recording)
        finally:
            if recording is not None:
                recording.close()
    except LogError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if summary:
        write_summary(result, summary)
    say(f"rebuilt from {path}: {result['status']}"
        + (f", recording {record}" if record else "") + (f", summary {summary}" if summary else ""))
    return 0 if result["status"] == "completed" else 1
