"""`dgvf record --scenario S --out RUN.mcap`: every message of a swarm, as it went over the wire.

An observer like the monitor: it subscribes to ``dgvf/<swarm>/**`` and to every liveliness token,
and publishes nothing anyone listens to. Each sample is stamped on Zenoh's thread as it arrives
(a callback that only appends to a queue); this loop writes the queue to MCAP
(recorder/writer.py) ten times a second. It asks the launcher for the epoch and the fleet's
config like any process and writes them, with the scenario and its overrides, as the run's
metadata, so a log rebuilds without the launcher. SIGINT, SIGTERM, the parent's end or --until
end it with both files closed and indexed.
"""

from __future__ import annotations

import os
import sys
import time
from collections import deque
from pathlib import Path

from dgvf.core.scenario import Scenario
from dgvf.runtime import protocol
from dgvf.runtime.net import Stop, fetch_epoch, open_session
from dgvf.runtime.reconfig import fleet_config
from dgvf.runtime.transport import ZenohTransport

from . import channels as C
from .writer import RunWriter

WRITE_EVERY = 0.1   # s of wall time
GRACE = 3.0         # s after --until's time, for messages in flight


def say(text: str) -> None:
    print(f"recorder: {text}", file=sys.stderr, flush=True)


def scenario_facts(s: Scenario, scenario: str, overrides: list[str], time_scale: float) -> dict:
    builtin = s.source.endswith("(built-in)")
    text = None if builtin else Path(scenario).read_text(encoding="utf-8")
    return {"scenario": scenario, "builtin": builtin, "scenario_text": text, "swarm": s.name,
            "overrides": list(overrides), "time_scale": time_scale, "duration": s.spec.duration,
            "robots": s.count}


def by_name(s: Scenario) -> list[str]:
    """Every key of the swarm a message can be on. In a closed network a publisher hears only of
    subscribers on its own keys (the access control's egress rule), so a key that no one but the
    recorder listens to (an agent's input log; a sink's coordination messages in a directed graph;
    telemetry without a monitor) would never reach a subscriber on ``**``: each is subscribed to
    by name, and ``**`` keeps what no name covers."""
    keys = protocol.Keys(s.name)
    names = [keys.events, keys.command, keys.plant_status]
    if s.spec.target is not None:
        names += [keys.pose(s.spec.target.name), keys.leader(s.spec.target.name)]
    for i in range(s.count):
        names += [keys.coord(i), keys.state(i), keys.stats(i), keys.inputs(i),
                  keys.robot_pose(i), keys.robot_cmd(i), keys.robot_sensed(i)]
    return names


def run(s: Scenario, scenario: str, overrides: list[str], out: str, connect: list[str],
        epoch: float | None = None, time_scale: float = 1.0, until: float | None = None,
        parent_pid: int | None = None, credentials=None, zenoh_config: str | None = None) -> int:
    import zenoh

    stop = Stop(parent_pid)
    keys = protocol.Keys(s.name)
    facts = scenario_facts(s, scenario, overrides, time_scale)
    arrived: deque = deque()   # (UNIX ns, key, payload or None, put): appended on Zenoh's threads
    put = zenoh.SampleKind.PUT
    names = set(by_name(s))

    def on_sample(smp) -> None:
        arrived.append((time.time_ns(), str(smp.key_expr), smp.payload.to_bytes(), True))

    def on_any(smp) -> None:
        if str(smp.key_expr) not in names:
            on_sample(smp)

    session = open_session("client", connect, stop=stop, credentials=credentials, config_file=zenoh_config,
                           announce=say)
    started = time.monotonic()
    try:
        writer = RunWriter(out, s)
    except BaseException:
        session.close()
        raise
    try:
        session.declare_subscriber(keys.everything, on_any)
        for key in sorted(names):
            session.declare_subscriber(key, on_sample)
        session.liveliness().declare_subscriber(keys.alive_all, lambda smp: arrived.append(
            (time.time_ns(), str(smp.key_expr), None, smp.kind == put)), history=True)
        net = ZenohTransport(session)
        token = net.token(keys.alive("recorder", "recorder"))
        if epoch is None:
            epoch = fetch_epoch(net, keys, stop, say)
        if epoch is not None:
            config = fleet_config(keys, net, timeout=0.5)
            facts.update(epoch=epoch, config=None if config is None else C.as_builtins(config))
            writer.run_facts(facts)   # now: a recorder killed later leaves a log that still reads
        end = None if until is None or epoch is None else epoch + until / time_scale + GRACE
        say(f"running as pid {os.getpid()}: recording {keys.everything} to {out}")
        while stop.wait_until(time.time() + WRITE_EVERY):
            _drain(arrived, writer)
            if end is not None and time.time() > end:
                break
        token.undeclare()
    finally:
        session.close()     # no callback runs after this
        try:
            _drain(arrived, writer)
        finally:
            writer.close()
    wall = time.monotonic() - started
    say(f"wrote {writer.messages} messages ({writer.bytes_in / 1e6:.1f} MB off the wire, {writer.undecoded} "
        f"undecoded) in {wall:.0f} s to {out} ({Path(out).stat().st_size / 1e6:.1f} MB)")
    return 0


def _drain(arrived: deque, writer: RunWriter) -> None:
    """What is queued now (not what arrives meanwhile: a flood must not keep the loop from its stop)."""
    for _ in range(len(arrived)):
        ns, key, payload, put = arrived.popleft()
        if payload is None:
            writer.liveliness(ns, key, put)
        else:
            writer.message(ns, key, payload)
