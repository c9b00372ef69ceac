"""A fleet that a stranger cannot stop: live attacks, scheduled faults that heal, honest results and a
closed network, with real processes, a real router and real signals (docs/reliability.md)."""

from __future__ import annotations

import json
import socket
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from runtime_helpers import (
    LiveRun,
    Processes,
    ask_epoch,
    free_port,
    processes_with,
    run_env,
    wait_sim,
    wait_until,
)

from dgvf.core.scenario import load
from dgvf.monitor.series import read
from dgvf.runtime.net import open_session
from dgvf.runtime.redteam import NOT_A_TIME, Attacker, far_future_epoch

pytestmark = pytest.mark.fleet
CIRCLE = "paper-experiment-circle"


def test_attacks_on_a_running_fleet_are_counted_and_leave_it_within_tolerance(tmp_path):
    """Absurd values and times from the future (which no check lets through), a mirrored lie
    and a flood of 1e5 junk messages, on a fleet without credentials: no agent dies; the first
    two change nothing, and after the other two the fleet is back within tolerance."""
    s = load(CIRCLE)
    env = run_env()
    with LiveRun([CIRCLE, "--duration", "32"], tmp_path, env) as run:
        session = open_session("client", [run.endpoint()])
        try:
            epoch = ask_epoch(session, s.name)
            att = Attacker(session, s.name, epoch)
            w2 = s.w2_ref[2]
            wait_sim(epoch, 6.0)
            att.absurd_coord(2, count=10, value=1e308, gap=0.05)  # one a tick: the rings keep them all
            att.pose("target", [1e308, 1e308], count=10, gap=0.05)
            wait_sim(epoch, 8.0)
            att.future_coord(2, [0.0, w2 + s.spec.speeds.w2 * 1e6], t_sim=1e6)
            att.pose("target", list(s.target_motion.position(1e6)), t_sim=1e6)
            wait_sim(epoch, 10.0)
            att.mirror(2, (0.0, 1.0), duration=4.0)
            wait_sim(epoch, 21.0)
            flood_s = att.flood(2, count=100_000)
            att.close()
        finally:
            session.close()
        code, summary, _ = run.wait(120)
    assert code == 0, (tmp_path / "launcher.err").read_text()
    assert summary["status"] == "completed" and summary["processes"]["died"] == []
    m = summary["messages"]
    reasons = m["rejected_by_reason"]
    assert reasons.get("out of range", 0) >= 2 * 10 + 5 * 10   # agents 1 and 3; every agent for the target
    assert reasons.get("from the future", 0) >= 2 + 5
    assert reasons.get("replayed", 0) >= 100                    # the mirror: same incarnation and numbers
    assert reasons.get("malformed", 0) >= 1                     # the flood's junk that reached a ring
    assert m["guard_events"] == 0 and summary["agents"]["restarts"] == 0
    # the flood's cost stays on its own key: every other link keeps its latency
    others = {k: v for k, v in m["links"].items() if not k.startswith("2->")}
    assert max(v["latency_ms"]["p99"] for v in others.values()) < 100.0, others
    tol = summary["tolerances"]
    t, path, coord = (np.array(v) for v in read(tmp_path / "recording.rrd").maxima())
    ok = (path <= tol["path"]) & (coord <= tol["coord"])

    def within(a, b):
        return bool(ok[(t >= a) & (t < b)].all())

    assert within(5.5, 10.0)                      # converged; absurd values and future times change nothing
    assert within(19.0, 21.0)                     # back within tolerance within 5 s of the mirror's end
    assert within(21.0 + flood_s + 5.0, 32.0)     # and of the flood's
    assert flood_s < 5.0 and np.isfinite(path[-1])
    assert processes_with(env) == []


def test_start_signals_that_are_not_a_time_or_not_the_launchers_are_ignored(tmp_path):
    """A stranger answering the start query with nan, inf or a time 1e6 s ahead: the agents wait
    for a believable epoch. An agent started by hand starts with any believable one; an agent
    the launcher started (the run key in its environment) ignores a believable but unsigned one
    (a stranger's: once believed by every agent, it ended the run early) and starts only with
    the one tagged under its run key (dgvf.runtime.signing)."""
    from dgvf.runtime import signing

    env = run_env()
    procs = Processes(env)
    run_key = signing.new_key()
    launched = Processes(dict(env, **{signing.RUN_KEY_ENV: run_key}))
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    try:
        procs.start(["router", "--listen", endpoint], tmp_path / "router.log")
        assert wait_until(lambda: socket.socket().connect_ex(("127.0.0.1", port)) == 0, 10)
        session = open_session("client", [endpoint])
        try:
            att = Attacker(session, CIRCLE)
            att.fake_epoch([*NOT_A_TIME, far_future_epoch()])
            by_hand = procs.start(["agent", "--scenario", CIRCLE, "--id", "0", "--connect", endpoint],
                                  tmp_path / "agent-0.log")
            child = launched.start(["agent", "--scenario", CIRCLE, "--id", "1", "--connect", endpoint],
                                   tmp_path / "agent-1.log")
            logs = [tmp_path / "agent-0.log", tmp_path / "agent-1.log"]
            for log in logs:
                assert wait_until(lambda log=log: "ignored a start signal" in log.read_text(), 30), log.read_text()
                assert "running as pid" not in log.read_text()
            epoch = time.time() + 1.0
            unsigned = session.declare_queryable(f"dgvf/{CIRCLE}/epoch",
                                                 lambda q: q.reply(q.key_expr, repr(epoch).encode()))
            assert wait_until(lambda: "running as pid" in logs[0].read_text(), 30), logs[0].read_text()
            refused = f"not from the launcher (epoch {epoch!r})"   # this one, not the fakes
            assert wait_until(lambda: refused in logs[1].read_text(), 30), logs[1].read_text()
            assert "running as pid" not in logs[1].read_text()
            reply = signing.epoch_reply(epoch, CIRCLE, bytes.fromhex(run_key))
            signed = session.declare_queryable(f"dgvf/{CIRCLE}/epoch", lambda q: q.reply(q.key_expr, reply))
            assert wait_until(lambda: "running as pid" in logs[1].read_text(), 30), logs[1].read_text()
            assert by_hand.poll() is None and child.poll() is None
            for q in (unsigned, signed):
                q.undeclare()
            att.close()
        finally:
            session.close()
    finally:
        launched.stop()
        procs.stop()
    assert processes_with(env) == []


SCHEDULE = ("faults.schedule=["
            "{kind='kill', at=7.0, duration=3.0, robots=[2]},"
            "{kind='pause', at=15.0, duration=4.0, robots=[4]},"
            "{kind='partition', at=24.0, duration=4.0, groups=[[0,1],[2,3,4]]},"
            "{kind='router_restart', at=32.0, duration=3.0},"
            "{kind='target_blackout', at=41.0, duration=4.0}]")


def test_scheduled_faults_heal_and_the_fleet_is_back_within_tolerance(tmp_path):
    """Real signals on real processes (kill -9, SIGSTOP and SIGCONT, the router killed and started
    again), a partition and a blackout of the target: each heals, the fleet is back within
    tolerance, and the killed robot resumes where it was (tests/test_lockstep_faults.py has the
    same kinds in lock step)."""
    env = run_env()
    with LiveRun([CIRCLE, "--duration", "52", "--set", SCHEDULE], tmp_path, env) as run:
        code, summary, _ = run.wait(240)
    assert code == 0, (tmp_path / "launcher.err").read_text()
    assert summary["status"] == "completed" and summary["processes"]["died"] == []
    faults = {f["kind"]: f for f in summary["faults"]}
    assert set(faults) == {"kill", "pause", "partition", "router_restart", "target_blackout"}
    log2 = (tmp_path / "logs" / "agent-2.log").read_text()
    for f in faults.values():
        why = json.dumps({"fault": f, "agents": summary["agents"], "final": summary.get("final")}) + "\n" + log2
        assert f["started_at"] is not None and f["healed_at"] is not None, why
        assert f["recovery_s"] is not None and f["recovery_s"] <= 8.0, why
    # a router restart is not N agent restarts; the killed robot is the one restart
    assert summary["agents"]["restarts"] == 1 and summary["agents"]["restarted"] == {"2": 1}
    assert log2.count("running as pid") == 2 and "resumed at x = (" in log2  # not from its start pose
    assert summary["messages"]["guard_events"] == 0
    links = summary["messages"]["links"]
    assert links["2->1"]["dropped_by_faults"] > 0 and links["1->0"]["dropped_by_faults"] == 0   # the cut
    # traffic flows again soon after the router's return: the first complete sample
    t, path, _ = (np.array(v) for v in read(tmp_path / "recording.rrd").maxima())
    back = faults["router_restart"]["healed_at"]
    reported = t[(t > back) & np.isfinite(path)]
    assert reported.size and reported[0] - back <= 1.5, reported[:3]
    assert processes_with(env) == []


def test_a_fleet_whose_robots_all_die_fails_and_says_so(tmp_path):
    env = run_env()
    kill = "faults.schedule=[{kind='kill', at=6.0, robots=[0,1,2,3,4]}]"
    with LiveRun([CIRCLE, "--duration", "9", "--set", kill], tmp_path, env) as run:
        code, summary, stdout = run.wait(120)
    assert code == 1 and summary["status"] == "failed"
    assert summary["converged_at"] is None  # the fleet converged by 6 s, then nobody reported
    assert "not running at the end: agent-0, agent-1, agent-2, agent-3, agent-4" in summary["processes"]["died"]
    assert summary["samples"]["complete"] < summary["samples"]["total"]
    assert "failed" in stdout
    assert processes_with(env) == []


def test_the_launcher_restarts_a_dead_agent_with_backoff(tmp_path):
    env = run_env()
    with LiveRun([CIRCLE, "--duration", "16", "--restart", "on-failure"], tmp_path, env) as run:
        log = tmp_path / "logs" / "agent-2.log"
        session = open_session("client", [run.endpoint()])
        try:
            wait_sim(ask_epoch(session, CIRCLE), 3.0)   # the death happens mid-run
        finally:
            session.close()
        pid = int(log.read_text().split("running as pid ")[1].split()[0])
        subprocess.run(["kill", "-9", str(pid)], check=True)
        code, summary, _ = run.wait(120)
    assert code == 0 and summary["status"] == "completed"
    history = summary["processes"]["history"]
    assert [h["event"] for h in history if h["process"] == "agent-2"] == ["died", "restarted"]
    assert summary["agents"]["restarted"] == {"2": 1} and summary["agents"]["reporting"] == 5
    assert summary["converged_at"] is not None
    assert processes_with(env) == []


def test_dgvf_run_uses_an_existing_secured_router(tmp_path):
    """A site's router, started on its own from `dgvf credentials`' configuration; `dgvf run`
    starts none and every process presents its certificate to this one."""
    from runtime_helpers import DGVF, dgvf_run

    env = run_env()
    procs = Processes(env)
    port = free_port()
    creds = tmp_path / "creds"
    made = subprocess.run([*DGVF, "credentials", CIRCLE, "--out", str(creds), "--listen", f"tls/127.0.0.1:{port}"],
                          capture_output=True, text=True, timeout=60)
    assert made.returncode == 0 and "router.json5" in made.stdout, made.stderr
    try:
        procs.start(["router", "--config", str(creds / "router.json5")], tmp_path / "router.log")
        assert wait_until(lambda: socket.socket().connect_ex(("127.0.0.1", port)) == 0, 10)
        proc, summary = dgvf_run([CIRCLE, "--duration", "8", "--router", f"tls/localhost:{port}",
                                  "--credentials", str(creds)], tmp_path / "run", env, timeout=180)
    finally:
        procs.stop()
    assert proc.returncode == 0 and summary["status"] == "completed", proc.stderr
    assert "router" not in summary["processes"]["pids"] and summary["converged_at"] is not None
    assert processes_with(env) == []


UNEVEN = "groups[0].w2_offset=[0.0, 0.8, 1.6, 3.4, 4.6]"   # was 2 pi i / 5: evenly spaced


def send_command(endpoint: str, *extra: str) -> float:
    """`dgvf command` with the uneven spacing; returns the t_apply it chose."""
    from runtime_helpers import DGVF

    out = subprocess.run([*DGVF, "command", CIRCLE, "--connect", endpoint, "--set", UNEVEN, *extra],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "reconfiguration 1 " in out.stdout, out.stdout + out.stderr
    return float(out.stdout.split("applies at t = ")[1].split()[0])


def test_a_closed_network_refuses_strangers_and_forgers_and_takes_the_commanders_reconfiguration(tmp_path):
    """--secure: mutual TLS and access control from the scenario, on a real router, with the
    robots behind `dgvf plant` in ROS 2 layouts (plant.format = rmw_zenoh: poses and commands on
    the ROS 2 topics' keys, outside dgvf/<swarm>/**, which the generated access control must let
    through, or every robot would stop). Strangers cannot connect; agent 3's identity cannot put
    on another robot's key, the monitor's cannot put at all, and neither can reconfigure the
    fleet (the router drops it: no process hears it); the commander's reconfiguration (`dgvf
    command` with its credentials) is the fleet's first and reaches every robot.
    tests/test_lockstep_faults.py checks the reconfiguration's arithmetic."""
    import zenoh

    from dgvf.runtime import protocol as P
    from dgvf.runtime import security

    s = load(CIRCLE)
    env = run_env()
    run = LiveRun([CIRCLE, "--secure", "--plant", "external", "--set", "plant.format=rmw_zenoh",
                   "--duration", "24"], tmp_path, env)
    creds = tmp_path / "credentials"
    forged = "groups[0].w2_offset=[0.0, 0.3, 0.6, 0.9, 1.2]"
    try:
        endpoint = run.endpoint()
        assert endpoint.startswith("tls/localhost:")

        def client(identity: str | None, directory: Path = creds):
            c = zenoh.Config()
            c.insert_json5("mode", '"client"')
            c.insert_json5("scouting/multicast/enabled", "false")
            c.insert_json5("connect/endpoints", json.dumps([endpoint]))
            if identity is not None:
                c.insert_json5("transport/link/tls",
                               json.dumps(security.Credentials(directory, identity).client_tls()))
            return zenoh.open(c)

        with pytest.raises(zenoh.ZError):
            client(None)  # no certificate
        foreign = tmp_path / "foreign"
        security.make(s, foreign, ["localhost"], ["tls/127.0.0.1:1"])
        with pytest.raises(zenoh.ZError):
            client("agent-3", foreign)  # a certificate the swarm's CA did not sign
        as3, as_monitor = client("agent-3"), client("monitor")
        try:
            epoch = ask_epoch(as3, s.name)
            wait_sim(epoch, 5.0)
            for session in (as3, as_monitor):
                msg = P.Reconfigure(P.VERSION, 1, (time.time() - epoch) + 1.0, time.time(), [forged])
                session.put(P.Keys(CIRCLE).command, P.encode(msg))
                session.declare_publisher(P.Keys(CIRCLE).command).put(P.encode(msg))
            a3, am = Attacker(as3, s.name, epoch), Attacker(as_monitor, s.name, epoch)
            for _ in range(5):
                a3.absurd_coord(2, count=10)   # agent 3's identity on agent 2's key: the router drops it
                am.absurd_coord(1, count=10)   # the monitor may not put at all
                a3.absurd_coord(3, count=2)    # its own key: delivered, and refused by the receivers
                time.sleep(0.5)
        finally:
            as3.close()
            as_monitor.close()
        wait_sim(epoch, 9.0)
        # the commander's is the fleet's first: the launcher never heard the forged ones
        t_apply = send_command(endpoint, "--credentials", str(creds))
        code, summary, _ = run.wait(120)
    finally:
        run.stop()
    assert code == 0 and summary["status"] == "completed", (tmp_path / "launcher.err").read_text()
    assert summary["safety"]["stopped_at_the_end"] == []    # the ROS 2 poses passed the access control
    links = summary["messages"]["links"]
    assert links["2->1"]["rejected"] == links["2->3"]["rejected"] == 0   # never reached anyone
    assert links["1->0"]["rejected"] == links["1->2"]["rejected"] == 0
    assert links["3->2"]["rejected"] >= 10 and links["3->4"]["rejected"] >= 10
    [rc] = summary["reconfigurations"]
    assert rc["overrides"] == [UNEVEN] and abs(rc["applied_at"] - t_apply) < 1e-3
    assert rc["robots_not_switched"] == [] and rc["time_to_formation_s"] is not None, rc
    assert summary["converged_at"] is not None, summary["final"]
    for i in range(5):
        log = (tmp_path / "logs" / f"agent-{i}.log").read_text()
        assert log.count("admitted") == 1 and "refused a reconfiguration" not in log, log
    assert not {"replayed", "too late", "invalid reconfiguration"} & set(summary["messages"]["rejected_by_reason"])
    assert processes_with(env) == []
