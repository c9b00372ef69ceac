"""The distributed runtime with real processes, a real Zenoh router and real Rerun files."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import msgspec
import numpy as np
import pytest
from runtime_helpers import (
    DGVF,
    LiveRun,
    Processes,
    ask_epoch,
    dgvf_run,
    free_port,
    processes_with,
    run_env,
    wait_sim,
    wait_until,
)

pytestmark = pytest.mark.fleet


CIRCLE = "paper-experiment-circle"


@dataclass
class Fleet:
    code: int
    summary: dict
    stdout: str
    out: Path
    epoch: float
    heard: list[tuple[str, bytes]]   # every sample on the swarm's keys, read by an outside session
    leftovers: list[int]


@pytest.fixture(scope="module")
def fleet(tmp_path_factory) -> Fleet:
    """paper-experiment-circle (5 robots, a moving target) in `dgvf run` for 20 s, staggered
    (network.stagger), with an outside session that hears every key of the swarm meanwhile.
    The read-only checks below share it."""
    from zenoh.handlers import FifoChannel

    from dgvf.runtime.net import open_session

    out = tmp_path_factory.mktemp("fleet")
    env = run_env()
    with LiveRun([CIRCLE, "--duration", "20", "--set", "network.stagger=true"], out, env) as run:
        session = open_session("client", [run.endpoint()])
        try:
            sub = session.declare_subscriber(f"dgvf/{CIRCLE}/**", FifoChannel(1 << 17))
            epoch = ask_epoch(session, CIRCLE)
            code, summary, stdout = run.wait(120)
            heard = [(str(x.key_expr), x.payload.to_bytes()) for x in iter(sub.try_recv, None)]
        finally:
            session.close()
    return Fleet(code, summary, stdout, out, epoch, heard, processes_with(env))


def test_experiment_converges_with_every_robot_its_own_process(fleet):
    summary = fleet.summary
    assert fleet.code == 0, (fleet.out / "launcher.err").read_text()
    assert summary["mode"] == "distributed" and summary["robots"] == 5
    assert summary["converged_at"] is not None, summary
    assert summary["final"]["path_error_max"] <= 0.01
    assert max(summary["final"]["coord_error_max"]) <= 0.02
    assert summary["status"] == "completed" and summary["processes"]["died"] == []
    pids = {name: p[0] for name, p in summary["processes"]["pids"].items()}
    agents = {pids[f"agent-{i}"] for i in range(5)}
    assert len(agents) == 5 and len(set(pids.values())) == len(pids) == 9  # router, monitor, recorder, target, 5 agents
    a = summary["agents"]
    assert (a["alive"], a["restarts"], a["reporting"], a["holding"]) == (5, 0, 5, [])
    # every robot reports (5 Hz telemetry); under load a report can miss its sample now and then
    samples = summary["samples"]
    assert samples["total"] >= 95 and samples["complete"] >= 0.97 * samples["total"], samples
    m = summary["messages"]
    assert m["rejected"] == 0 and m["rejected_by_reason"] == {} and m["dropped_by_faults"] == 0
    assert m["guard_events"] == 0
    assert "recording:" in fleet.stdout and "summary:" in fleet.stdout
    assert fleet.leftovers == []  # no process outlives `dgvf run`


def test_recording_holds_the_series_of_every_robot_and_every_edge(fleet):
    from rerun.chunk import RrdReader

    from dgvf.monitor.series import read

    summary, out = fleet.summary, fleet.out
    chunks = list(RrdReader(str(out / "recording.rrd")).stream())
    entities = {c.entity_path for c in chunks}
    assert {"/world/robots", "/world/orbits", "/world/target", "/log"} <= entities

    def names(entity):
        for c in chunks:
            if c.entity_path == entity and c.is_static:
                cols = [n for n in c.to_record_batch().schema.names if n.endswith(":names")]
                if cols:
                    return c.to_record_batch().column(cols[0]).to_pylist()[0]
        return None

    series = read(out / "recording.rrd")
    assert series.robots == 5 and len(series) >= 95  # 5 Hz for 20 s
    assert names("/errors/path") == [f"robot {i}" for i in range(5)]
    assert max(series.path[-1]) == pytest.approx(summary["final"]["path_error_max"], rel=1e-9)
    edges = ["0-1", "0-4", "1-2", "2-3", "3-4"]
    assert [len(c) for c in series.coord[-1]] == [len(edges)] * 2
    for m in ("w1", "w2"):
        assert names(f"/errors/coord/{m}") == [f"{m} {e}" for e in edges]
    # a sample taken before both ends of an edge reported holds nan for it (a gap in the plot)
    w2 = np.array([c[1] for c in series.coord])
    w2 = w2[np.isfinite(w2).any(axis=1)]
    assert np.nanmax(w2[-1]) <= 0.02
    assert np.nanmax(w2[0]) > 0.1  # the errors start large: it converged
    assert series.converged_at(summary["tolerances"]["path"], summary["tolerances"]["coord"]) == \
        pytest.approx(summary["converged_at"], abs=1e-6)   # the monitor's own judgement, read back


def test_only_w_id_sequence_and_times_cross_between_agents(fleet):
    """Everything on the swarm's keys, read off the network by an outside session."""
    from dgvf.core.scenario import load

    s = load(CIRCLE)
    kinds = {}
    for key, payload in fleet.heard:
        kinds.setdefault(key.split("/")[-1], []).append((key, payload))
    # (and, the run being recorded, each agent's input log for the recorder: no agent hears it)
    assert set(kinds) == {"coord", "state", "stats", "pose", "inputs"}
    assert len(kinds["coord"]) > 5 * 30 * 15  # 5 agents at 30 Hz for most of 20 s
    for key, payload in kinds["coord"]:
        assert len(payload) < 64
        fields = msgspec.msgpack.decode(payload)
        assert [type(f) for f in fields] == [int, int, int, int, float, float, list]
        version, sender, _incarnation, seq, _t_sim, _t_wall, w = fields
        assert [type(c) for c in w] == [float, float]  # (w1, w2) and nothing else
        assert key == f"dgvf/{s.name}/agent/{sender}/coord" and version == 2 and seq >= 0
    # What each agent listens to: its graph neighbours' coordination keys, the target's pose, and
    # the commander's reconfigurations (dgvf command; none from agents).
    for i in range(5):
        log = (fleet.out / "logs" / f"agent-{i}.log").read_text()
        line = next(x for x in log.splitlines() if "subscribes to:" in x)
        keys = line.split("subscribes to:")[1].split()
        expected = [f"dgvf/{s.name}/agent/{j}/coord" for j in s.graph.neighbours[i]]
        assert keys == [*expected, f"dgvf/{s.name}/target/target/pose", f"dgvf/{s.name}/command"]


def test_staggered_agents_tick_at_their_own_offsets_on_the_shared_grid(fleet):
    """network.stagger: robot i stamps tick k (simulated time k T) about i/N of a period after the
    grid, and counts its lateness from there. Lateness common to every agent cancels in the
    spread of the residuals; a low quantile keeps the load of other processes out."""
    from dgvf.core.scenario import load

    s = load(CIRCLE)
    T, n = 1.0 / s.spec.network.rate_hz, s.count
    after_grid: dict[int, list[float]] = {i: [] for i in range(n)}
    stats: dict[int, list] = {}
    for key, payload in fleet.heard:
        kind, fields = key.rsplit("/", 1)[1], msgspec.msgpack.decode(payload)
        if kind == "coord" and fields[4] > 0.5:   # when, after the grid, it stamped t_sim
            after_grid[fields[1]].append(fields[5] - (fleet.epoch + fields[4]))
        elif kind == "stats" and fields[3] > 2.0:  # its counters (ticks, late, ...) after 2 s
            stats[fields[1]] = fields
    assert all(len(v) >= 60 for v in after_grid.values()) and len(stats) == n
    residual = [float(np.quantile(after_grid[i], 0.1)) - i / n * T for i in range(n)]
    assert min(residual) > -0.5e-3, residual            # never before its offset
    assert min(residual) < T / (2 * n), residual        # and on it, not shifted
    assert max(residual) - min(residual) < T / (2 * n), residual  # offsets of T / n apart, not 0
    for i in range(1, n):  # counted from the grid, robots 3 and 4 (0.6 and 0.8 T) would be always late
        _v, _id, _inc, _t, _wall, ticks, late = stats[i][:7]
        assert late < 0.5 * ticks, (i, ticks, late)
        log = (fleet.out / "logs" / f"agent-{i}.log").read_text()
        assert f"({1e3 * i / n * T:.1f} ms after the grid)" in log


def test_an_event_triggered_fleet_of_processes_sends_far_fewer_messages(tmp_path):
    """network.trigger = event over a real router (tests/test_lockstep_events.py has every paper
    scenario): converged, at most a quarter of the ticks sent on, every agent at least at every
    heartbeat; at time scale 2 (60 Hz of ticks in wall time)."""
    import math

    from dgvf.core.scenario import load

    env = run_env()
    proc, summary = dgvf_run([CIRCLE, "--duration", "14", "--time-scale", "2", "--set", "network.trigger=event"],
                             tmp_path, env, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert summary["status"] == "completed" and summary["converged_at"] is not None, summary["final"]
    s = load(CIRCLE, ["network.trigger=event"])
    heartbeat_ticks = math.floor(s.spec.network.event.heartbeat * s.spec.network.rate_hz + 1e-9)
    agents = summary["messages"]["agents"]
    assert sorted(agents, key=int) == [str(i) for i in range(5)]
    for i, a in agents.items():
        assert a["ticks"] / heartbeat_ticks - 2 <= a["sent"] <= 0.375 * a["ticks"], (i, a)
    total = sum(a["ticks"] for a in agents.values())
    assert summary["messages"]["sent"] == sum(a["sent"] for a in agents.values()) < 0.25 * total
    assert summary["messages"]["rejected"] == 0
    assert processes_with(env) == []


def start_swarm(tmp_path: Path, procs: Processes, scenario: str, extra: list[str] = ()):
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    procs.start(["router", "--listen", endpoint], tmp_path / "router.log")
    assert wait_until(lambda: socket.socket().connect_ex(("127.0.0.1", port)) == 0, 10)
    epoch = time.time() + 4.0
    common = ["--scenario", scenario, "--connect", endpoint, "--epoch", repr(epoch), *extra]
    procs.start(["target", *common], tmp_path / "target.log")
    for i in range(5):
        procs.start(["agent", "--id", str(i), *common], tmp_path / f"agent-{i}.log")
    return endpoint, epoch, common


def test_the_monitor_can_be_killed_and_restarted_without_disturbing_the_agents(tmp_path):
    """At time scale 2: the first monitor is killed at t = 6 s, a second one starts at 8 s and
    follows the fleet to 20 s."""
    procs = Processes(run_env())
    try:
        _endpoint, epoch, common = start_swarm(tmp_path, procs, CIRCLE, ["--time-scale", "2"])
        first = procs.start(["monitor", *common, "--no-status", "--summary", str(tmp_path / "first.json")],
                            tmp_path / "monitor-1.log")
        wait_sim(epoch, 6.0, 2.0)
        first.send_signal(signal.SIGKILL)
        first.wait(5)
        wait_sim(epoch, 8.0, 2.0)
        second = procs.start(["monitor", *common, "--no-status", "--until", "20",
                              "--summary", str(tmp_path / "second.json"),
                              "--record", str(tmp_path / "second.rrd")], tmp_path / "monitor-2.log")
        assert second.wait(60) == 0
        summary = json.loads((tmp_path / "second.json").read_text())
    finally:
        procs.stop()
    assert summary["agents"]["restarts"] == 0 and summary["agents"]["reporting"] == 5
    assert summary["sim_time"] >= 20.0 and summary["status"] == "completed"
    assert summary["final"]["path_error_max"] <= 0.005
    assert summary["messages"]["guard_events"] == 0
    for i in range(5):  # the agents never noticed: never restarted, never held a step
        log = (tmp_path / f"agent-{i}.log").read_text()
        assert log.count("running as pid") == 1 and "holding" not in log


def agents_running(out: Path, count: int = 5) -> bool:
    logs = [out / "logs" / f"agent-{i}.log" for i in range(count)]
    return all(p.exists() and "running as pid" in p.read_text() for p in logs)


def running_for(out: Path, t_sim: float) -> bool:
    """The monitor's summary (rewritten every second while the run goes on) is past ``t_sim``."""
    try:
        return json.loads((out / "summary.json").read_text())["sim_time"] >= t_sim
    except (OSError, ValueError, KeyError):
        return False


def test_no_process_is_left_after_an_interrupt(tmp_path):
    env = run_env()
    launcher = subprocess.Popen([*DGVF, "run", CIRCLE, "--out", str(tmp_path)],
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert wait_until(lambda: agents_running(tmp_path), 60)
        launcher.send_signal(signal.SIGINT)
        assert launcher.wait(30) == 130
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()
    assert wait_until(lambda: processes_with(env) == [], 10), processes_with(env)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "interrupted"  # never mistaken for a complete run


def test_a_dead_child_is_reported_and_nothing_is_left(tmp_path):
    """With every agent its own program (--agent-start exec; the other runs fork them)."""
    env = run_env()
    launcher = subprocess.Popen([*DGVF, "run", CIRCLE, "--duration", "8", "--agent-start", "exec", "--out",
                                 str(tmp_path)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert wait_until(lambda: running_for(tmp_path, 1.0), 60)   # killed mid-run
        pid = int((tmp_path / "logs" / "agent-2.log").read_text().split("running as pid ")[1].split()[0])
        subprocess.run(["kill", "-9", str(pid)], check=True)
        out, err = launcher.communicate(timeout=120)
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()
    assert launcher.returncode == 1, err  # a robot died and nobody restarted it: the run failed
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert any("agent-2" in e and "exit code -9" in e for e in summary["processes"]["died"]), summary["processes"]
    assert b"agent-2" in err and b"failed" in out
    assert summary["agents"]["alive"] == 4
    assert summary["converged_at"] is None  # samples without robot 2 are not within tolerance
    assert any(e["text"] == "agent 2 lost" for e in summary["events"])
    assert wait_until(lambda: processes_with(env) == [], 10), processes_with(env)


def test_children_exit_when_the_launcher_is_killed(tmp_path):
    env = run_env()
    launcher = subprocess.Popen([*DGVF, "run", "paper-experiment-circle", "--out", str(tmp_path)],
                                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        assert wait_until(lambda: len(processes_with(env)) >= 9, 60)
        launcher.kill()
        launcher.wait()
    finally:
        if launcher.poll() is None:
            launcher.kill()
    assert wait_until(lambda: processes_with(env) == [], 15), processes_with(env)


def test_a_serving_monitor_records_too_and_ends_by_the_clock_without_agents(tmp_path):
    """--serve hosts the gRPC stream and the web viewer while also writing the .rrd; with --epoch
    and --until it ends on time even when no agent ever reports."""
    import urllib.request

    env = run_env()
    procs = Processes(env)
    try:
        port = free_port()
        endpoint = f"tcp/127.0.0.1:{port}"
        procs.start(["router", "--listen", endpoint], tmp_path / "router.log")
        assert wait_until(lambda: socket.socket().connect_ex(("127.0.0.1", port)) == 0, 10)
        rrd = tmp_path / "live.rrd"
        # t = 0 a few seconds ahead: a monitor owes the samples from its own start on, and a serving
        # monitor once took over 2 s to start in CI, so an epoch of now left it one sample of three
        monitor = procs.start(["monitor", "--scenario", "paper-experiment-circle", "--connect", endpoint,
                               "--epoch", repr(time.time() + 8), "--until", "3", "--serve", "--record", str(rrd),
                               "--summary", str(tmp_path / "summary.json"), "--no-status"], tmp_path / "monitor.log")

        def viewer_up():
            try:
                return urllib.request.urlopen("http://127.0.0.1:9090/", timeout=1).status == 200
            except OSError:
                return False

        assert wait_until(viewer_up, 20), (tmp_path / "monitor.log").read_text()
        assert monitor.wait(30) == 1  # no agent ever reported: the run failed
        log = (tmp_path / "monitor.log").read_text()
        assert "http://127.0.0.1:9090/" in log and "every interface (0.0.0.0)" in log
        assert "t = 3 s reached, but 5 of 5 robots did not report at the end" in log
        from rerun.chunk import RrdReader

        entities = {c.entity_path for c in RrdReader(str(rrd)).stream()}
        assert {"/world/target/path", "/errors/path", "/errors/coord/w1"} <= entities  # the static part
        done = json.loads((tmp_path / "summary.json").read_text())
        assert done["agents"]["reporting"] == 0 and done["status"] == "failed"
        assert done["samples"]["total"] >= 3 and done["samples"]["complete"] == 0  # empty samples by the clock
    finally:
        procs.stop()
    assert processes_with(env) == []


def test_an_agent_waits_for_a_late_router_and_names_a_missing_one(tmp_path):
    """Containers start in any order: a client retries its router, then fails with a clear error."""
    env = dict(run_env(), DGVF_CONNECT_TIMEOUT="2")
    procs = Processes(env)
    try:
        port = free_port()
        endpoint = f"tcp/127.0.0.1:{port}"
        common = ["--scenario", "paper-experiment-circle", "--connect", endpoint, "--epoch", repr(time.time() + 3)]
        missing = procs.start(["agent", "--id", "0", *common], tmp_path / "missing.log")
        assert missing.wait(30) == 1
        assert f"error: no Zenoh router at {endpoint} (tried for 2 s" in (tmp_path / "missing.log").read_text()

        env["DGVF_CONNECT_TIMEOUT"] = "30"
        late = procs.start(["agent", "--id", "0", *common], tmp_path / "late.log")
        time.sleep(1.0)  # the router comes up after the agent (nothing to wait on: it is not there yet)
        procs.start(["router", "--listen", endpoint], tmp_path / "router.log")
        assert wait_until(lambda: "running as pid" in (tmp_path / "late.log").read_text(), 30), \
            (tmp_path / "late.log").read_text()
        assert late.poll() is None
    finally:
        procs.stop()
    assert processes_with(env) == []
