"""The real-robot shape with real processes: agents that only read poses and send commands.

The plant (`dgvf plant`) stands in for the robots and the motion-capture system; in the blackout
test this file is the motion-capture system itself, so that it can stop publishing poses. The
safety filter in a fleet (two robots head-on, with and without it) is checked in lock step
(tests/test_lockstep_robots.py), and poses and commands in ROS 2 layouts through a closed network
with the secure fleet of tests/test_reliability.py.
"""

from __future__ import annotations

import socket
import time

import pytest
import zenoh
from runtime_helpers import LiveRun, Processes, free_port, processes_with, run_env, wait_until
from zenoh.handlers import FifoChannel

from dgvf.core.scenario import load
from dgvf.runtime import protocol as P
from dgvf.runtime.net import open_session

pytestmark = pytest.mark.fleet
CIRCLE = "paper-experiment-circle"


#: the share of the second half's samples (15 to 30 s) that must be within tolerance: over 240
#: seeds in lock step and 10 real runs the least was 0.87, and 3 of the 250 were below 0.9
#: (bench/plant_convergence.py; docs/real-robots.md, "What the tests assert")
SHARE_WITHIN = 0.75
NOISY = ["plant.kind=external", "plant.latency_ms=30", "plant.pose_noise_std=0.005", "tolerances.path=0.03",
         "safety.distance=0.02"]


def true_closest(plant_log: str) -> float:
    """The closest two robots came, true positions at every plant tick (from `dgvf plant`'s log)."""
    line = next(x for x in plant_log.splitlines() if "closest pair (true positions" in x)
    return float(line.split("):", 1)[1].split()[0])


def test_the_experiment_converges_with_an_external_plant(tmp_path):
    """paper-experiment-circle with `dgvf plant` as the robots: 30 ms actuation latency, 5 mm pose
    noise, the CBF filter on (D = 0.02 m). The path error is measured on the noisy poses, so it is
    judged at 30 mm (6 sigma).

    What is asserted is what was measured to hold, not one draw of converged_at: near the
    formation's closest approach the filter bends two robots round each other by up to a few
    centimetres now and then, at times set by the noise and the processes' timing, so converged_at
    (the first time after which every sample stays within tolerance) falls anywhere from 4 s to
    the end, and 2 % of seeded runs end just outside. Instead: most of the second half's samples
    within tolerance, and never two robots closer than D in their true positions (the monitor's
    samples carry the pose noise, so their closest pair can read a centimetre short). The filter
    keeps D from a start outside the distance it keeps (dgvf check warns of one inside): this
    scenario's seeded start is. tests/test_lockstep_robots.py checks the same in lock step."""
    import numpy as np

    from dgvf.core.scenario.check import unsafe_start
    from dgvf.monitor.series import read

    assert unsafe_start(load(CIRCLE, NOISY)) == []
    env = run_env()
    with LiveRun([CIRCLE, "--duration", "30", *(x for o in NOISY for x in ("--set", o))], tmp_path, env) as run:
        code, summary, _ = run.wait(180)
    assert code == 0, (tmp_path / "launcher.err").read_text()
    assert summary["status"] == "completed" and summary["processes"]["died"] == []
    tol = summary["tolerances"]
    series = read(tmp_path / "recording.rrd")
    t, ok = np.array(series.t), np.array(series.within(tol["path"], tol["coord"], complete=False))
    assert ok[t >= 15.0].mean() >= SHARE_WITHIN, (ok[t >= 15.0].mean(), series.maxima()[1])
    assert summary["messages"]["safety_filter"]["ticks_changed"] > 0   # the filter is active
    assert true_closest((tmp_path / "logs" / "plant.log").read_text()) >= 0.02
    assert summary["safety"]["stopped_at_the_end"] == []
    assert processes_with(env) == []


def test_a_pose_blackout_stops_the_robot_and_the_telemetry_says_so(tmp_path):
    """Robot 0's poses come from this test; when they stop, the agent's commands fall to zero
    within the pose timeout and its state reports `stopped`; fresh poses start it again."""
    s = load(CIRCLE)
    keys = P.Keys(s.name)
    env = run_env()
    procs = Processes(env)
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    overrides = ["--set", "plant.kind=external", "--set", "plant.pose_timeout=0.3"]
    try:
        procs.start(["router", "--listen", endpoint], tmp_path / "router.log")
        assert wait_until(lambda: socket.socket().connect_ex(("127.0.0.1", port)) == 0, 10)
        session = open_session("client", [endpoint])
        try:
            epoch = time.time() + 3.0
            session.declare_queryable(keys.epoch, lambda q: q.reply(q.key_expr, repr(epoch).encode()))
            commands = session.declare_subscriber(keys.robot_cmd(0), FifoChannel(10000))
            states = session.declare_subscriber(keys.state(0), FifoChannel(10000))
            poses = session.declare_publisher(keys.robot_pose(0), congestion_control=zenoh.CongestionControl.DROP)
            procs.start(["target", "--scenario", CIRCLE, "--connect", endpoint, *overrides], tmp_path / "target.log")
            agent = procs.start(["agent", "--scenario", CIRCLE, "--id", "0", "--connect", endpoint, *overrides],
                                tmp_path / "agent.log")
            y0 = s.initial_state(0)
            validator = P.Validator()
            seq = 0

            def publish_poses(until_sim: float) -> None:
                nonlocal seq
                while (t := time.time() - epoch) < until_sim:
                    if t >= 0:
                        seq += 1
                        poses.put(P.encode(P.RobotPose(P.VERSION, 0, 1, seq, t, time.time(),
                                                       list(y0[:s.n]), y0[s.n])))
                    time.sleep(0.01)

            def drain():
                cmds = [validator.command(bytes(m.payload), 0, 2) for m in iter(commands.try_recv, None)]
                sts = [validator.state(bytes(m.payload), 0, s.n, s.m) for m in iter(states.try_recv, None)]
                return [c for c in cmds if c is not None], [x for x in sts if x is not None]

            publish_poses(4.0)  # the robot is held at its start: the field keeps asking it to move
            cmds, sts = drain()
            moving = [c for c in cmds if c.t_sim > 1.0]
            assert moving and all(c.u[0] > 0.0 for c in moving), cmds[-5:]
            assert sts and not sts[-1].stopped
            blackout = time.time() - epoch
            cmds, sts = [], []

            def stopped_reported() -> bool:  # the telemetry says `stopped`, a tick past the timeout
                c, st = drain()
                cmds.extend(c)
                sts.extend(st)
                return any(x.stopped and x.t_sim > blackout + 0.4 for x in sts)

            assert wait_until(stopped_reported, 10), sts[-3:]
            late = [c for c in cmds if c.t_sim > blackout + 0.3 + 0.1]
            assert late and all(c.u == [0.0, 0.0] for c in late), late[:3]
            publish_poses(blackout + 3.0)  # poses again: moving again
            cmds, sts = drain()
            assert any(c.u[0] > 0.0 for c in cmds), cmds[-5:]
            assert sts and not sts[-1].stopped
            assert agent.poll() is None
        finally:
            session.close()
    finally:
        procs.stop()
    assert processes_with(env) == []
