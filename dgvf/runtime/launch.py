"""`dgvf run SCENARIO`: the router, the target, one agent per robot and the monitor, each its own
OS process, for the scenario's duration; then everything is stopped and the summary printed.

Children are started before this process opens its own Zenoh session (a fork after opening one
hangs the child) and stopped by their pids (dgvf.runtime.supervisor): no process outlives a run
that returns, is interrupted, or loses a child. The start is a barrier: agents ask for the shared
epoch, which this process answers once every agent's liveliness token is up. During the run it
executes the schedule's process faults (dgvf.runtime.injector), restarts dead agents if asked
to, and shows progress from the monitor's summary, which the monitor rewrites every second.

It also keeps the fleet's latest live reconfiguration (`dgvf command`, dgvf.runtime.command):
it hears ``command``, admits what the agents admit, and answers ``config`` with the latest, the
run's own overrides and the clock, so a commander and a process started later agree with the fleet.

With ``router`` it uses an existing router (zenohd on a site, say) instead of starting one;
with ``credentials`` (or ``secure``, which makes them) every process presents its own
certificate and the router enforces the scenario's access control (dgvf.runtime.security).

The result is honest: the summary says whether the run completed, was interrupted or failed,
which processes died and when, and the exit status is non-zero unless it completed.
"""

from __future__ import annotations

import json
import os
import socket
import sys
import time
import uuid
from pathlib import Path

from dgvf.core.scenario.build import Scenario, load
from dgvf.runtime import protocol
from dgvf.runtime.net import Stop, open_session
from dgvf.runtime.schedule import windows
from dgvf.runtime.supervisor import Supervisor

RUN_ID_ENV = "DGVF_RUN_ID"
EXIT_COMPLETED, EXIT_FAILED, EXIT_INTERRUPTED = 0, 1, 130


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


def fault_overrides(delay_ms, jitter_ms, loss_pct) -> list[str]:
    out = []
    if delay_ms is not None or jitter_ms is not None:
        out.append(f"faults.delay={{time_ms = {delay_ms or 0.0}, jitter_ms = {jitter_ms or 0.0}}}")
    if loss_pct is not None:
        out.append(f"faults.loss={{percent = {loss_pct}}}")
    return out


def say(text: str) -> None:
    print(f"dgvf run: {text}", file=sys.stderr, flush=True)


def _fmt(v, unit: str = "") -> str:
    return "n/a" if v is None else f"{v:.2e}{unit}"


def report(data: dict) -> list[str]:
    """The summary in a few lines, with units (the JSON file has everything)."""
    f, tol, m = data["final"], data["tolerances"], data.get("messages", {})
    conv = data.get("converged_at")
    lines = [f"{data['scenario']}: {data.get('status', '?')}, {data['robots']} robots, "
             f"{data['sim_time']:.1f} s simulated",
             f"  converged at {'never' if conv is None else f'{conv:.1f} s'}; final path error "
             f"{_fmt(f['path_error_max'], ' m')} (tolerance {tol['path']:g} m), coordination error "
             f"{' / '.join(_fmt(c) for c in f['coord_error_max'])} (tolerance {tol['coord']:g})"]
    if m:
        lat, age = m["latency_ms"], m["information_age_ms"]
        lines.append(f"  messages: {m['sent']} sent, {m['received']} received, {m['lost']} lost, "
                     f"{m['dropped_by_faults']} dropped by injected faults, {m['rejected']} rejected"
                     + (f" ({', '.join(f'{k}: {v}' for k, v in m['rejected_by_reason'].items())})"
                        if m.get("rejected_by_reason") else ""))
        lines.append(f"  latency p50 {lat['p50']} ms, p99 {lat['p99']} ms; information age p50 {age['p50']} ms, "
                     f"p99 {age['p99']} ms; ticks on time {m['ticks']['on_time_pct']} %")
    a = data.get("agents", {})
    if a:
        lines.append(f"  agents: {a.get('reporting')} of {data['robots']} reporting at the end, "
                     f"{a.get('restarts')} restarts" + (f", holding: {a['holding']}" if a.get("holding") else ""))
    for rc in data.get("reconfigurations", []):
        back = rc.get("back_within_tolerance_at")
        lines.append(f"  reconfiguration {rc['seq']} ({rc['what']}): applied at {rc['applied_at']} s, within "
                     "tolerance of the new formation "
                     + ("never" if back is None else f"at {back} s ({rc['time_to_formation_s']} s after)")
                     + (f"; robots {rc['robots_not_switched']} did not switch" if rc.get("robots_not_switched")
                        else ""))
    for fault in data.get("faults", []):
        back = fault.get("back_within_tolerance_at")
        lines.append(f"  fault {fault['index']} ({fault['what']}): started {fault['started_at']} s, healed "
                     f"{fault['healed_at']} s, back within tolerance "
                     + ("never" if back is None else f"at {back} s ({fault['recovery_s']} s after the heal)"))
    for died in data.get("processes", {}).get("died", []):
        lines.append(f"  died: {died}")
    return lines


class LiveStatus:
    """Progress from the summary the monitor rewrites every second (rich on a terminal)."""

    def __init__(self, summary: Path, total: float):
        from dgvf.progress import Progress

        self.summary, self.total = summary, total
        self.bar = Progress("dgvf run", total, delay=0.0)
        self.last = 0.0

    def update(self, t_sim: float, up: int, count: int) -> None:
        if time.monotonic() - self.last < 0.5:
            return
        self.last = time.monotonic()
        note = f"agents {up}/{count}"
        try:
            d = json.loads(self.summary.read_text())
            conv = d.get("converged_at")
            note += (f"  path {_fmt(d['final']['path_error_max'], ' m')}  coord "
                     f"{_fmt(max((c for c in d['final']['coord_error_max'] if c is not None), default=None))}"
                     f"  converged {'-' if conv is None else f'at {conv:.1f} s'}")
        except (OSError, ValueError, KeyError, TypeError):
            pass
        self.bar.update(min(max(t_sim, 0.0), self.total), note)

    def close(self) -> None:
        self.bar.close()


def run(scenario: str, overrides: list[str], duration: float | None = None, time_scale: float = 1.0,
        record: str | None = None, summary: str | None = None, out_dir: str | None = None,
        delay_ms: float | None = None, jitter_ms: float | None = None, loss_pct: float | None = None,
        start_timeout: float | None = None, router: str | None = None, credentials: str | None = None,
        secure: bool = False, restart: str = "never", zenoh_config: str | None = None,
        plant: str | None = None, agent_start: str = "fork") -> int:
    from dgvf.runtime import security
    from dgvf.runtime.security import Credentials

    overrides = list(overrides) + fault_overrides(delay_ms, jitter_ms, loss_pct)
    if plant is not None:
        overrides.append(f"plant.kind={plant}")
    if duration is not None:
        overrides.append(f"duration={float(duration)}")
    s: Scenario = load(scenario, overrides)  # validated (and expressions cached) before anything starts
    ws = windows(s.spec.faults)
    if router is not None and any(w.kind == "router_restart" for w in ws):
        raise SystemExit("error: the scenario restarts the router (faults.schedule), which needs "
                         "`dgvf run` to start its own router: drop --router")
    from dgvf.core.scenario.check import analyse

    for w in analyse(s).warnings:
        say(f"warning: {w}")
    T = s.spec.duration
    out = Path(out_dir or f"out/{s.name}-{time.strftime('%Y%m%d-%H%M%S')}")
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    record = record or str(out / "recording.rrd")
    summary_path = Path(summary or out / "summary.json")
    summary_path.unlink(missing_ok=True)
    state_dir = out / "state"
    for old in state_dir.glob("*.state"):  # records of an earlier run in this directory
        old.unlink()

    creds_dir = None
    if credentials is not None:
        creds_dir = Path(credentials)
    elif secure:
        creds_dir = out / "credentials"
    scheme = "tls" if creds_dir is not None else "tcp"
    if router is not None:
        endpoint, listen, port = router, None, None
    else:
        port = free_port()
        listen = f"{scheme}/127.0.0.1:{port}"
        endpoint = f"{scheme}/localhost:{port}" if creds_dir is not None else listen
    if creds_dir is not None and credentials is None:
        security.make(s, creds_dir, ["localhost", "127.0.0.1"], [listen])
        say(f"credentials and the router's access control in {creds_dir}")
    launcher_creds = Credentials(creds_dir, "launcher") if creds_dir is not None else None

    # Every child carries the run's id in its environment (inherited if set: tests use it to find
    # every process of a run).
    env = dict(os.environ, **{RUN_ID_ENV: os.environ.get(RUN_ID_ENV) or uuid.uuid4().hex})
    sup = Supervisor(logs, env, restart, fork_agents=agent_start == "fork", preload=(scenario, overrides))
    stop = Stop()
    me = str(os.getpid())
    common = ["--connect", endpoint, "--time-scale", repr(time_scale), "--exit-with-parent", me]
    if creds_dir is not None:
        common += ["--credentials", str(creds_dir)]
    if zenoh_config:
        common += ["--zenoh-config", zenoh_config]
    for o in overrides:
        common += ["--set", o]
    router_args = None
    if router is None:
        router_args = ["router", "--listen", listen, "--exit-with-parent", me]
        if creds_dir is not None:
            router_args += ["--config", str(creds_dir / "router.json5")]
    interrupted = False
    epoch: list[float] = []
    session = injector = status = None

    def t_sim() -> float:
        return (time.time() - epoch[0]) * time_scale if epoch else 0.0

    def start_router() -> bool:
        child = sup.spawn("router", router_args)
        if not wait_for_port(port, 20.0, lambda: child.running):
            say(f"the router did not start (see {child.log})")
            return False
        return True

    try:
        if router_args is not None and not start_router():
            return EXIT_FAILED
        monitor = sup.spawn("monitor", ["monitor", "--scenario", scenario, *common, "--record", record,
                                        "--summary", str(summary_path), "--until", repr(T), "--no-status"])
        if s.spec.target is not None:
            sup.spawn("target", ["target", "--scenario", scenario, *common], restartable=True)
        if s.spec.plant.kind == "external":  # the robots' stand-in hardware and motion capture
            sup.spawn("plant", ["plant", "--scenario", scenario, *common], restartable=True)
        for i in range(s.count):
            sup.spawn(f"agent-{i}", ["agent", "--scenario", scenario, "--id", str(i), *common,
                                     "--state-file", str(state_dir / f"agent-{i}.state")], restartable=True)
        say(f"{s.count} agents, router at {endpoint}{' (started here)' if router is None else ''}, "
            f"logs in {logs}")
        # only after every child is started
        session = open_session("client", [endpoint], credentials=launcher_creds, config_file=zenoh_config)
        import zenoh
        from zenoh.handlers import RingChannel

        keys = protocol.Keys(s.name)

        def on_query(query):
            if epoch:
                query.reply(query.key_expr, repr(epoch[0]).encode())

        epoch_queryable = session.declare_queryable(keys.epoch, on_query)  # noqa: F841 (held for the run)
        from dgvf.runtime.command import ConfigStore

        store = ConfigStore(scenario, s, overrides, time_scale)
        if (why := protocol.overrides_problem(list(overrides))) is not None:
            # the fleet's config could not be decoded: say so now rather than at `dgvf command`
            print(f"dgvf run: this run's own overrides cannot be sent to late starters ({why}); "
                  f"`dgvf command` will not reach this fleet", file=sys.stderr, flush=True)
        config_queryable = session.declare_queryable(  # noqa: F841 (held for the run)
            keys.config, lambda query: query.reply(query.key_expr, store.reply))
        commands = session.declare_subscriber(keys.command, RingChannel(16))

        def follow_commands() -> None:
            payloads = []
            while (smp := commands.try_recv()) is not None:
                payloads.append(smp.payload.to_bytes())
            if payloads:
                msg = store.receive(payloads, t_sim())
                if msg is not None:
                    say(f"reconfiguration {msg.seq} at t = {msg.t_apply:.3f} s: {' '.join(msg.overrides)}")
                elif store.reconfig.last_problem:
                    say(f"refused a reconfiguration: {store.reconfig.last_problem}")
        events = session.declare_publisher(keys.events, congestion_control=zenoh.CongestionControl.BLOCK,
                                           reliability=zenoh.Reliability.RELIABLE)
        alive_sub = session.liveliness().declare_subscriber(f"dgvf/{s.name}/alive/agent/*",
                                                            RingChannel(1 << 14), history=True)
        up: set[int] = set()

        def follow_liveliness() -> None:
            while (smp := alive_sub.try_recv()) is not None:
                i = protocol.Keys.agent_id(str(smp.key_expr))
                if i is not None:
                    (up.add if smp.kind == zenoh.SampleKind.PUT else up.discard)(i)

        limit = start_timeout if start_timeout is not None else 30.0 + 0.5 * s.count
        deadline = time.monotonic() + limit
        while len(up) < s.count:
            if stop.stopped:
                interrupted = True
                return EXIT_INTERRUPTED
            follow_liveliness()
            for _, text in sup.watch(0.0):
                say(f"{text} (before the start)")
            if time.monotonic() > deadline:
                missing = sorted(set(range(s.count)) - up)
                say(f"agents {missing[:20]} did not come up within {limit:.0f} s; stopping")
                return EXIT_FAILED
            time.sleep(0.05)
        epoch.append(time.time() + 0.5)
        store.started(epoch[0])
        say(f"all {s.count} agents up; start (sim time runs {time_scale:g}x wall time for {T:g} s)")

        from dgvf.runtime.injector import Injector

        def respawn_router(t: float) -> None:
            start_router()
            sup.history.append({"t": round(t, 3), "process": "router", "event": "restarted",
                                "why": "scheduled", "pid": sup.get("router").pid})

        injector = Injector(ws, sup, lambda ev: events.put(protocol.encode(ev)), say, respawn_router)
        status = LiveStatus(summary_path, T) if sys.stderr.isatty() else None
        end = epoch[0] + T / time_scale
        while monitor.running:
            if stop.stopped:
                interrupted = True
                break
            injector.due(t_sim())
            follow_liveliness()
            follow_commands()
            for _, text in sup.watch(t_sim()):
                if status is not None:
                    status.close()
                say(text)
            if status is not None:
                status.update(t_sim(), len(up), s.count)
            if time.time() > end + 20.0:
                say("the monitor did not finish within 20 s of the end; stopping it")
                break
            time.sleep(0.05)
    finally:
        if status is not None:
            status.close()
        # The monitor writes the summary on SIGTERM; agents and target next; the router last.
        sup.stop(["monitor"], grace=15.0)
        robots_alive = {n for n, c in sup.children.items() if n.startswith("agent-") and c.running}
        sup.stop([n for n in sup.children if n not in ("monitor", "router")], grace=5.0)
        if session is not None:
            session.close()
        sup.stop(["router"], grace=5.0)
        sup.close()
    return finish(s, summary_path, record, logs, sup, injector.done if injector else [], robots_alive,
                  interrupted)


def finish(s: Scenario, summary_path: Path, record: str, logs: Path, sup: Supervisor, executed: list,
           robots_alive: set[str], interrupted: bool) -> int:
    """Merge the launcher's view into the monitor's summary, print it, and choose the exit status."""
    try:
        data = json.loads(summary_path.read_text())
    except (OSError, ValueError):
        say(f"no summary was written (see {logs / 'monitor.log'})")
        return EXIT_INTERRUPTED if interrupted else EXIT_FAILED
    robots = {f"agent-{i}" for i in range(s.count)}
    lost = sorted(robots - robots_alive, key=lambda n: int(n.split("-")[1]))
    died = [f"{h['process']} (pid {h['pid']}) exit code {h['exit_code']} at t = {h['t']} s"
            for h in sup.history if h["event"] == "died"]
    if interrupted:
        status = "interrupted"
    elif lost:
        status = "failed"
        died.append(f"not running at the end: {', '.join(lost)}")
    elif data.get("status") != "completed":
        status = "failed"
    else:
        status = "completed"
    data["status"] = status
    data["processes"] = {"died": died, "history": sup.history, "faults_executed": executed,
                         "logs": str(logs), "pids": sup.pids}
    summary_path.write_text(json.dumps(data, indent=2) + "\n")
    for line in report(data):
        print(line)
    print(f"summary: {summary_path}")
    print(f"recording: {record}")
    return {"completed": EXIT_COMPLETED, "interrupted": EXIT_INTERRUPTED}.get(status, EXIT_FAILED)
