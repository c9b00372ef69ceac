"""`dgvf run SCENARIO`: the router, the target, one agent per robot and the monitor, each its own
OS process, for the scenario's duration; then everything is stopped and the summary printed.

Children are started with ``subprocess`` before this process opens its own Zenoh session (a fork
after opening one hangs the child), each with ``--exit-with-parent``, and stopped by their pids:
no process outlives a run that returns, is interrupted, or loses a child. The start is a
barrier: agents ask for the shared epoch, which this process answers once every agent's
liveliness token is up.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from dgvf.runtime import protocol
from dgvf.runtime.net import Stop, open_session
from dgvf.core.scenario.build import Scenario, load

RUN_ID_ENV = "DGVF_RUN_ID"


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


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


@dataclass
class Child:
    name: str
    proc: subprocess.Popen
    log: Path
    reported: bool = False


@dataclass
class Supervisor:
    log_dir: Path
    env: dict
    children: list[Child] = field(default_factory=list)

    def spawn(self, name: str, args: list[str]) -> Child:
        log = self.log_dir / f"{name}.log"
        with open(log, "wb") as fh:
            proc = subprocess.Popen([sys.executable, "-m", "dgvf.cli", *args], stdout=fh,
                                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=self.env)
        child = Child(name, proc, log)
        self.children.append(child)
        return child

    def deaths(self) -> list[Child]:
        """Children that exited since the last call."""
        out = []
        for c in self.children:
            if not c.reported and c.proc.poll() is not None:
                c.reported = True
                out.append(c)
        return out

    def stop(self, children: list[Child], grace: float) -> None:
        """SIGTERM, wait up to ``grace`` seconds, then SIGKILL what is left; reap everything."""
        for c in children:
            if c.proc.poll() is None:
                c.proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace
        for c in children:
            try:
                c.proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                c.proc.kill()
                c.proc.wait()


def fault_overrides(delay_ms, jitter_ms, loss_pct) -> list[str]:
    out = []
    if delay_ms is not None or jitter_ms is not None:
        out.append(f"faults.delay={{time_ms = {delay_ms or 0.0}, jitter_ms = {jitter_ms or 0.0}}}")
    if loss_pct is not None:
        out.append(f"faults.loss={{percent = {loss_pct}}}")
    return out


def say(text: str) -> None:
    print(f"dgvf run: {text}", file=sys.stderr, flush=True)


def run(scenario: str, overrides: list[str], duration: float | None = None, time_scale: float = 1.0,
        record: str | None = None, summary: str | None = None, out_dir: str | None = None,
        delay_ms: float | None = None, jitter_ms: float | None = None, loss_pct: float | None = None,
        start_timeout: float | None = None) -> int:
    overrides = list(overrides) + fault_overrides(delay_ms, jitter_ms, loss_pct)
    if duration is not None:
        overrides.append(f"duration={float(duration)}")
    s: Scenario = load(scenario, overrides)  # validated (and expressions cached) before anything starts
    T = s.spec.duration
    out = Path(out_dir or f"out/{s.name}-{time.strftime('%Y%m%d-%H%M%S')}")
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    record = record or str(out / "recording.rrd")
    summary = summary or str(out / "summary.json")
    Path(summary).unlink(missing_ok=True)
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    # Every child carries the run's id in its environment (inherited if set: tests use it to find
    # every process of a run).
    env = dict(os.environ, **{RUN_ID_ENV: os.environ.get(RUN_ID_ENV) or uuid.uuid4().hex})
    sup = Supervisor(logs, env)
    stop = Stop()
    me = str(os.getpid())
    common = ["--connect", endpoint, "--time-scale", repr(time_scale), "--exit-with-parent", me]
    for o in overrides:
        common += ["--set", o]
    source = scenario
    interrupted = False
    early: list[str] = []
    session = None
    try:
        router = sup.spawn("router", ["router", "--listen", endpoint, "--exit-with-parent", me])
        if not wait_for_port(port, 20.0, lambda: router.proc.poll() is None):
            say(f"the router did not start (see {router.log})")
            return 1
        monitor = sup.spawn("monitor", ["monitor", "--scenario", source, *common, "--record", record,
                                        "--summary", summary, "--until", repr(T), "--no-status"])
        target = None
        if s.spec.target is not None:
            target = sup.spawn("target", ["target", "--scenario", source, *common])
        agents = [sup.spawn(f"agent-{i}", ["agent", "--scenario", source, "--id", str(i), *common])
                  for i in range(s.count)]
        say(f"{s.count} agents, router at {endpoint}, logs in {logs}")
        session = open_session("client", [endpoint])  # only after every child is started
        keys = protocol.Keys(s.name)
        epoch: list[float] = []

        def on_query(query):
            if epoch:
                query.reply(query.key_expr, repr(epoch[0]).encode())

        queryable = session.declare_queryable(keys.epoch, on_query)
        from zenoh.handlers import FifoChannel

        alive_sub = session.liveliness().declare_subscriber(f"dgvf/{s.name}/alive/agent/*",
                                                            FifoChannel(4096), history=True)
        up: set[int] = set()
        limit = start_timeout if start_timeout is not None else 30.0 + 0.5 * s.count
        deadline = time.monotonic() + limit
        import zenoh

        while len(up) < s.count:
            if stop.stopped:
                interrupted = True
                return 130
            while (smp := alive_sub.try_recv()) is not None:
                i = protocol.Keys.agent_id(str(smp.key_expr))
                if i is not None:
                    (up.add if smp.kind == zenoh.SampleKind.PUT else up.discard)(i)
            for c in sup.deaths():
                early.append(f"{c.name} exited with code {c.proc.returncode} before the start (see {c.log})")
                say(early[-1])
            if time.monotonic() > deadline:
                missing = sorted(set(range(s.count)) - up)
                say(f"agents {missing[:20]} did not come up within {limit:.0f} s; stopping")
                return 1
            time.sleep(0.05)
        epoch.append(time.time() + 0.5)
        say(f"all {s.count} agents up; start (sim time runs {time_scale:g}x wall time for {T:g} s)")
        end = epoch[0] + T / time_scale
        while monitor.proc.poll() is None:
            if stop.stopped:
                interrupted = True
                break
            for c in sup.deaths():
                if c is not monitor:
                    early.append(f"{c.name} (pid {c.proc.pid}) exited with code {c.proc.returncode} "
                                 f"at sim time {max(0.0, (time.time() - epoch[0]) * time_scale):.1f} s (see {c.log})")
                    say(early[-1])
            if time.time() > end + 20.0:
                say("the monitor did not finish within 20 s of the end; stopping it")
                break
            time.sleep(0.1)
        del queryable, alive_sub
    finally:
        # The monitor writes the summary on SIGTERM; agents and target next; the router last.
        monitor_children = [c for c in sup.children if c.name == "monitor"]
        sup.stop(monitor_children, grace=15.0)
        sup.stop([c for c in sup.children if c.name not in ("monitor", "router")], grace=5.0)
        if session is not None:
            session.close()
        sup.stop([c for c in sup.children if c.name == "router"], grace=5.0)
    try:
        data = json.loads(Path(summary).read_text())
    except (OSError, ValueError):
        say(f"no summary was written (see {logs / 'monitor.log'})")
        return 130 if interrupted else 1
    data["processes"] = {"exited_early": early, "logs": str(logs),
                         "pids": {c.name: c.proc.pid for c in sup.children}}
    Path(summary).write_text(json.dumps(data, indent=2) + "\n")
    print(json.dumps({k: data[k] for k in ("scenario", "mode", "robots", "sim_time", "final", "converged_at",
                                            "tolerances", "agents") if k in data}, indent=2))
    m = data.get("messages", {})
    print(f"messages: {m.get('sent')} sent, {m.get('received')} received, {m.get('dropped_by_faults')} dropped "
          f"by faults, {m.get('rejected')} rejected, latency {m.get('latency_ms')}")
    print(f"summary: {summary}")
    print(f"recording: {record}")
    return 130 if interrupted else 0
