"""The real-robot shape with real processes: agents that only read poses and send commands.

The plant (`dgvf plant`) stands in for the robots and the motion-capture system; in the blackout
test this file is the motion-capture system itself, so that it can stop publishing poses.
"""

from __future__ import annotations

import itertools
import socket
import time

import zenoh
from runtime_helpers import LiveRun, Processes, processes_with, run_env, wait_until
from zenoh.handlers import FifoChannel

from dgvf.core.scenario.build import load
from dgvf.runtime import protocol as P
from dgvf.runtime.net import open_session

CIRCLE = "paper-experiment-circle"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_experiment_converges_with_an_external_plant(tmp_path):
    """paper-experiment-circle with `dgvf plant` as the robots: 30 ms actuation latency, 5 mm pose
    noise, the CBF filter on; the fleet converges and no two robots come closer than the distance.
    The path error is measured on the noisy poses, so it is judged at 30 mm (6 sigma: the worst of
    five robots over every sample of the run; the scenario's 5 mm is below that noise floor).
    D = 0.02 m keeps the unicycles' lookahead points 0.12 m apart, inside the formation's closest
    approach (0.14 m): with D = 0.05 m (0.15 m) the filter bends two robots round each other there
    by 30 to 45 mm now and then, so converged_at depends on when the run ends (docs/real-robots.md)."""
    env = run_env()
    with LiveRun([CIRCLE, "--plant", "external", "--duration", "30", "--set", "plant.latency_ms=30",
                  "--set", "plant.pose_noise_std=0.005", "--set", "tolerances.path=0.03",
                  "--set", "safety.distance=0.02"], tmp_path, env) as run:
        code, summary, _ = run.wait(180)
    assert code == 0, (tmp_path / "launcher.err").read_text()
    assert summary["status"] == "completed" and summary["processes"]["died"] == []
    # the filter is active (it changed about 800 of the 4 500 agent ticks in three runs, all of
    # which converged at 4.6 s, as without the filter)
    assert summary["converged_at"] is not None and summary["converged_at"] < 20.0, summary
    assert summary["messages"]["safety_filter"]["ticks_changed"] > 0
    assert summary["safety"]["violations"] == 0 and summary["safety"]["min_distance"] >= 0.02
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


def test_two_robots_sent_head_on_never_come_closer_than_the_safety_distance(tmp_path):
    """safety-head-on: two unicycles go round one circle in opposite directions and meet head-on
    at t = 5.2 s and 15.7 s. Every pose `dgvf plant` publishes (100 Hz, no noise: the robots'
    true positions) is read off the network: the centres never come closer than D = 0.1 m, and
    the robots pass each other (each goes on round the circle in its own direction)."""
    import math

    env = run_env()
    with LiveRun(["safety-head-on", "--duration", "20"], tmp_path, env) as run:
        session = open_session("client", [run.endpoint()])
        try:
            subs = [session.declare_subscriber(P.Keys("safety-head-on").robot_pose(i), FifoChannel(100000))
                    for i in range(2)]
            code, summary, _ = run.wait(180)
            validator = P.Validator()
            tracks = []
            for i, sub in enumerate(subs):
                poses = (validator.robot_pose(bytes(m.payload), i, 2) for m in iter(sub.try_recv, None))
                tracks.append({p.t_sim: p.p for p in poses if p is not None})
        finally:
            session.close()
    assert code == 0, (tmp_path / "launcher.err").read_text()
    common = sorted(set(tracks[0]) & set(tracks[1]))
    assert len(common) > 1500 and common[-1] > 19.0      # 100 Hz for 20 s, both meetings seen
    closest = min(math.dist(tracks[0][t], tracks[1][t]) for t in common)
    assert closest >= 0.1, closest
    assert summary["safety"]["violations"] == 0 and summary["messages"]["safety_filter"]["ticks_changed"] > 0

    def turned(track):  # the angle swept around the centre, unwrapped
        angles = [math.atan2(track[t][1], track[t][0]) for t in common]
        return sum(math.remainder(b - a, 2 * math.pi) for a, b in itertools.pairwise(angles))
    # nominally 0.3 rad/s for 20 s = 6 rad: past both meetings (at pi/2 and 3 pi/2 from the start)
    assert turned(tracks[0]) > 3 * math.pi / 2 + 0.5 and turned(tracks[1]) < -(3 * math.pi / 2 + 0.5)
    assert processes_with(env) == []


def test_a_closed_network_carries_the_ros2_layouts(tmp_path):
    """`--secure` with plant.format = rmw_zenoh: poses and commands travel on the ROS 2 topics'
    keys, outside dgvf/<swarm>/**, and the generated access control lets exactly those through
    (a denied pose would leave every robot stopped)."""
    env = run_env()
    with LiveRun([CIRCLE, "--plant", "external", "--secure", "--duration", "15", "--set", "plant.format=rmw_zenoh"],
                 tmp_path, env) as run:
        code, summary, _ = run.wait(180)
    assert code == 0, (tmp_path / "launcher.err").read_text()
    assert summary["status"] == "completed" and summary["safety"]["stopped_at_the_end"] == []
    assert summary["converged_at"] is not None, summary["final"]
    assert processes_with(env) == []
