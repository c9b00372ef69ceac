"""The run's message log (recorder/): MCAP files a ROS 2 reader and the mcap reader open, the
monitor rebuilt from them, and one robot replayed byte for byte on its recorded inputs.

Most tests record a fleet in lock step (dgvf.runtime.lockstep: the real loops on one virtual
clock, everything the bus carries written by the recorder's own writer) in a second or two; the
fleet tests at the end record real runs of `dgvf run` (every robot its own process, a real
router and the recorder process)."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.writer import Writer
from rosbags.rosbag2 import Reader as RosbagReader
from rosbags.typesys import Stores, get_typestore
from runtime_helpers import DGVF, Processes, dgvf_run, free_port, processes_with, run_env, wait_until

from dgvf.core.scenario import load
from dgvf.recorder import channels as C
from dgvf.recorder import views
from dgvf.recorder.log import LogError, RunLog
from dgvf.recorder.writer import RUN_METADATA, RunWriter, ros2_path
from dgvf.runtime import protocol as P
from dgvf.runtime.lockstep import Lockstep
from dgvf.runtime.rebuild import rebuild_summary
from dgvf.runtime.replay import replay_robot_log

CIRCLE = "paper-experiment-circle"
# a directed chain led by a pinned target: robot 0 hears the target's own parameter, robot j hears j - 1
DIRECTED_PINNED = ("table1-case1", ['graph={type="path", directed=true}', "target.leader={robots=[0], kc=4.0}"])
HEAD_ON = ("safety-head-on", [])   # an external plant: poses, commands, sensing and the safety filter


def record_lockstep(path: Path, scenario: str, overrides: list[str], duration: float) -> tuple[dict, Lockstep]:
    """A lock-step run of ``duration`` with everything on its bus written to ``path``."""
    s = load(scenario, [*overrides, f"duration={duration}"])
    writer = RunWriter(path, s)

    def tap(due: float, key: str, payload: bytes | None, put: bool) -> None:
        if payload is None:
            writer.liveliness(round(due * 1e9), key, put)
        else:
            writer.message(round(due * 1e9), key, payload)

    run = Lockstep(scenario, [*overrides, f"duration={duration}"], log_inputs=True, tap=tap)
    summary = run.run()
    writer.run_facts({"scenario": scenario, "builtin": True, "scenario_text": None, "swarm": s.name,
                      "overrides": [*overrides, f"duration={duration}"], "time_scale": 1.0,
                      "duration": duration, "robots": s.count, "epoch": run.epoch, "config": None})
    writer.close()
    return summary, run


@pytest.fixture(scope="module")
def circle_log(tmp_path_factory) -> tuple[Path, dict]:
    path = tmp_path_factory.mktemp("circle") / "run.mcap"
    summary, _ = record_lockstep(path, CIRCLE, [], 7.0)   # converged at 5.2 s
    return path, summary


# --- the channels -----------------------------------------------------------------------------

MESSAGES = [
    P.Coord(P.VERSION, 3, 0xDEADBEEF, 7, 0.1, 1.7e9 + 0.123456789, [0.1, 1 / 3]),
    P.State(P.VERSION, 1, 5, 10, 1.0, 1.7e9, [1.0, -2.5e-17], 0.5, [1.0, 2.0], [0.2, -1e300], 3, 1, False, True, 2),
    P.Stats(P.VERSION, 1, 5, 1.0, 1.7e9, 10, 1, 0, 10, 0, 0, 0, {"late": 2, "not finite": 1},
            [P.LinkStats(2, 3, 1, 0, 0, 0, 0, [0] * 12, [0] * 5, 1)]),
    P.Inputs(P.VERSION, 1, 5, 0, [P.TickInputs(3, 1.7e9 + 0.5, [[0, 5, 3], [P.INPUT_TARGET, 1, 4], [2, -1, -1]])]),
    P.Pose(P.VERSION, 9, 4, 2.0, 1.7e9, [1.0, 2.0]),
    P.Leader(P.VERSION, 9, 4, 2.0, 1.7e9, [12.5]),
    P.RobotPose(P.VERSION, 2, 8, 1, 2.0, 1.7e9, [1.0, 2.0, 3.0], -3.1),
    P.Command(P.VERSION, 2, 8, 1, 2.0, 1.7e9, [0.5, 0.1]),
    P.Sensed(P.VERSION, 2, 1, 2.0, 1.7e9, [[0.3, 0.4, 1.0]], [0.1, 0.2, 0.3, 0.4]),
    P.PlantStatus(P.VERSION, 1, 2, 3.0, 1.7e9, "mujoco", 20.5, 0, 1, 0.2, 1.5, [[0, 1, 2]], 0.25, 0),
    P.Event(P.VERSION, 1.0, 1.7e9, 0, "kill", "start", [1, 2], "agent 1 killed", b"\x00\xff tag"),
    P.Reconfigure(P.VERSION, 1, 5.0, 1.7e9, ["gains.k=2.0"]),
]


@pytest.mark.parametrize("msg", MESSAGES, ids=lambda m: type(m).__name__)
def test_every_message_comes_back_from_its_json_byte_for_byte(msg):
    payload = P.encode(msg)
    cls = type(msg)
    decoded, data = C.json_form(cls, payload)
    assert decoded == msg
    assert C.to_wire(cls, data) == payload
    obj = json.loads(data)
    assert list(obj) == [f.name for f in msgspec.structs.fields(cls)]     # named fields, for a plot
    schema = json.loads(C.json_schema(cls))
    assert schema["title"] == f"dgvf.{cls.__name__}" and "$ref" not in json.dumps(schema)
    assert set(schema["properties"]) == set(obj)


def test_a_payload_that_would_not_come_back_the_same_is_kept_whole(tmp_path):
    s = load(CIRCLE)
    odd = msgspec.msgpack.encode([P.VERSION, 1, 5, 0, 0.0, 1.7e9, [0.0, 0.0], "extra"])   # an extra field
    path = tmp_path / "odd.mcap"
    writer = RunWriter(path, s)
    writer.message(1, f"dgvf/{s.name}/agent/1/coord", odd)
    writer.message(2, f"dgvf/{s.name}/agent/1/coord", b"\xc1 not msgpack")
    writer.message(3, f"dgvf/{s.name}/something/new", P.encode(MESSAGES[0]))
    nan = P.encode(P.State(P.VERSION, 1, 5, 10, 1.0, 1.7e9, [math.nan, 0.0], 0.5, [1.0, 2.0], [0.0, math.inf], 3,
                           1, False, False))   # JSON has no number for these, nor ROS 2 a pose
    writer.message(4, f"dgvf/{s.name}/agent/1/state", nan)
    writer.run_facts({"swarm": s.name, "epoch": None, "time_scale": 1.0})
    writer.close()
    got = [(r.key, r.payload) for r in RunLog(path).messages()]
    assert got == [(f"dgvf/{s.name}/agent/1/coord", odd), (f"dgvf/{s.name}/agent/1/coord", b"\xc1 not msgpack"),
                   (f"dgvf/{s.name}/something/new", P.encode(MESSAGES[0])), (f"dgvf/{s.name}/agent/1/state", nan)]
    assert writer.undecoded == 4


KEY_KINDS = ["agent/1/coord", "agent/1/state", "agent/1/stats", "agent/1/inputs", "target/target/pose",
             "robot/1/pose", "robot/1/cmd", "robot/1/sensed", "plant/status", "events", "command", "not/a/key"]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(KEY_KINDS),
                          st.one_of(st.binary(max_size=80),
                                    st.sampled_from([P.encode(m) for m in MESSAGES]),
                                    # a real message with one byte changed
                                    st.tuples(st.sampled_from([P.encode(m) for m in MESSAGES]), st.integers(0, 200),
                                              st.integers(0, 255)).map(lambda t: t[0][:t[1]] + bytes([t[2]])
                                                                        + t[0][t[1] + 1:]))),
                max_size=30))
def test_whatever_arrives_comes_back_from_the_log_byte_for_byte(tmp_path_factory, arrivals):
    """The recorder keeps every payload on every key, well-formed or not: the log gives back the
    bytes that arrived, in order, and nothing it writes raises."""
    s = load(CIRCLE)
    path = tmp_path_factory.mktemp("fuzz") / "run.mcap"
    writer = RunWriter(path, s)
    sent = [(f"dgvf/{s.name}/{kind}", payload) for kind, payload in arrivals]
    for n, (key, payload) in enumerate(sent):
        writer.message(1_700_000_000_000_000_000 + n, key, payload)
    writer.run_facts({"swarm": s.name, "epoch": None, "time_scale": 1.0})
    writer.close()
    assert [(r.key, r.payload) for r in RunLog(path).messages()] == sent


def test_a_file_that_is_not_a_run_log_is_refused_by_name(tmp_path):
    bad = tmp_path / "notes.mcap"
    bad.write_bytes(b"not an mcap file")
    with pytest.raises(LogError, match=r"notes\.mcap: not a readable MCAP file"):
        RunLog(bad)
    other = tmp_path / "other.mcap"
    with open(other, "wb") as f:
        w = Writer(f)
        w.start()
        w.finish()
    with pytest.raises(LogError, match=rf"other\.mcap: no '{RUN_METADATA}' metadata"):
        RunLog(other)
    proc = subprocess.run([*DGVF, "monitor", "--from", str(bad)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "notes.mcap: not a readable MCAP file" in proc.stderr


# --- the files, as their readers see them -----------------------------------------------------


def check_files(path: Path, s) -> dict[str, int]:
    """The mcap reader validates both files (CRCs, summary, chunk indexes, schemas), rosbags opens
    the ROS 2 one as a bag and decodes every message; returns the ROS 2 messages by topic."""
    for p in (path, ros2_path(path)):
        with open(p, "rb") as f:
            records = list(StreamReader(f, validate_crcs=True).records)   # raises on a bad CRC or record
        assert records
        with open(p, "rb") as f:
            summary = make_reader(f).get_summary()
        assert summary is not None and summary.chunk_indexes and summary.statistics.message_count > 0
        assert sum(summary.statistics.channel_message_counts.values()) == summary.statistics.message_count
        with open(p, "rb") as f:   # every message through the chunk indexes
            assert sum(1 for _ in make_reader(f).iter_messages()) == summary.statistics.message_count
        encodings = {(sc.name, sc.encoding) for sc in summary.schemas.values()}
        if p == path:
            assert ("dgvf.Coord", "jsonschema") in encodings and ("dgvf.State", "jsonschema") in encodings
        else:
            assert {e for _, e in encodings} == {"ros2msg"}
    typestore = get_typestore(Stores.ROS2_HUMBLE)
    counts: dict[str, int] = {}
    with RosbagReader(ros2_path(path)) as bag:
        assert {c.ext.serialization_format for c in bag.connections} == {"cdr"}
        for conn, stamp, raw in bag.messages():
            msg = typestore.deserialize_cdr(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.msgtype == "geometry_msgs/msg/PoseStamped":
                assert msg.header.frame_id == views.FRAME and stamp > 0
                assert abs(msg.pose.orientation.w ** 2 + msg.pose.orientation.z ** 2 - 1.0) < 1e-12
    return counts


def test_the_files_open_in_the_mcap_reader_and_as_a_ros2_bag(circle_log):
    path, _ = circle_log
    s = load(CIRCLE)
    counts = check_files(path, s)
    assert set(counts) == {f"/robot{i}/pose" for i in range(s.count)} | {"/target/pose"}
    # a robot's pose in the bag is its state in the JSON channel, message for message
    typestore = get_typestore(Stores.ROS2_HUMBLE)
    with RosbagReader(ros2_path(path)) as bag:
        conn = next(c for c in bag.connections if c.topic == "/robot2/pose")
        poses = [typestore.deserialize_cdr(raw, conn.msgtype) for _, _, raw in bag.messages([conn])]
    states = [msgspec.msgpack.decode(r.payload, type=P.State) for r in RunLog(path).messages()
              if r.key == f"dgvf/{s.name}/agent/2/state"]
    assert len(poses) == len(states) > 10
    assert [(p.pose.position.x, p.pose.position.y) for p in poses] == [tuple(st.x) for st in states]


def test_an_external_plant_s_poses_and_commands_are_in_the_bag(tmp_path):
    path = tmp_path / "run.mcap"
    record_lockstep(path, *HEAD_ON, 2.0)
    counts = check_files(path, load(HEAD_ON[0]))
    assert counts["/robot0/cmd_vel"] > 50 and counts["/robot1/pose"] > 50


# --- the monitor rebuilt ----------------------------------------------------------------------


def comparable(summary: dict) -> dict:
    """A summary without what only the launcher adds, the events in a fixed order (liveliness is
    heard in any order)."""
    out = {k: v for k, v in summary.items() if k != "processes"}
    out["events"] = sorted(summary.get("events", []), key=json.dumps)
    return out


def test_the_monitor_rebuilt_from_the_log_writes_the_live_summary(circle_log, tmp_path):
    path, live = circle_log
    rebuilt = rebuild_summary(RunLog(path), say=lambda text: None)
    assert rebuilt["status"] == "completed" and rebuilt["converged_at"] is not None
    assert comparable(rebuilt) == comparable(live)


# --- one robot replayed -----------------------------------------------------------------------


REPLAYED = {   # case: (scenario, overrides, robots replayed)
    "directed-pinned": (*DIRECTED_PINNED, (0, 4, 8)),
    "head-on": (*HEAD_ON, (0, 1)),
    # injected delay, jitter and loss: the links' generators are seeded, their clock is the tick's
    "delay-and-loss": (CIRCLE, ["faults.delay={time_ms = 30.0, jitter_ms = 10.0}", "faults.loss={percent = 20}"],
                       (0, 2)),
    "event-triggered": (CIRCLE, ["network.trigger=event"], (0, 2)),
}


@pytest.mark.parametrize("case", ["circle", *REPLAYED])
def test_a_robot_replayed_on_its_inputs_sends_the_same_bytes(case, circle_log, tmp_path):
    if case == "circle":
        path, robots = circle_log[0], range(5)
    else:
        path = tmp_path / "run.mcap"
        scenario, overrides, robots = REPLAYED[case]
        summary, _ = record_lockstep(path, scenario, overrides, 3.0)
        if case == "delay-and-loss":
            assert summary["messages"]["dropped_by_faults"] > 50
    log = RunLog(path)
    for i in robots:
        r = replay_robot_log(log, i)
        # in lock step the log holds everything the bus carried: nothing unaccounted for either
        assert r.identical and r.unlogged == 0, (i, r)
        # every tick's coordination message (or, on events, some), telemetry, statistics, commands
        assert r.ticks > 50 and r.compared > (r.ticks if case != "event-triggered" else 20)


def altered(src: Path, dst: Path, key: str, seq: int, change) -> None:
    """``src`` copied to ``dst`` with message ``seq`` on ``key`` changed by ``change`` (its JSON object)."""
    with open(src, "rb") as f, open(dst, "wb") as out:
        reader = make_reader(f)
        w = Writer(out)
        header = reader.get_header()
        w.start(header.profile, header.library)
        schemas, channels = {}, {}
        for schema, channel, message in reader.iter_messages():
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding,
                                                          schemas[schema.id], channel.metadata)
            data = message.data
            if channel.metadata.get("key") == key and json.loads(data).get("seq") == seq:
                obj = json.loads(data)
                change(obj)
                data = json.dumps(obj).encode()
            w.add_message(channels[channel.id], message.log_time, data, message.publish_time)
        for m in reader.iter_metadata():
            w.add_metadata(m.name, m.metadata)
        w.finish()


def test_one_altered_input_is_found_with_its_time_field_and_values(circle_log, tmp_path):
    path, _ = circle_log
    s = load(CIRCLE)
    bad = tmp_path / "altered.mcap"
    # robot 3's coordination message 40 (sent at t = 41/30 s): its w2 a millionth off
    key = P.Keys(s.name).coord(3)
    altered(path, bad, key, 40, lambda obj: obj["w"].__setitem__(1, obj["w"][1] + 1e-6))
    assert replay_robot_log(RunLog(path), 2).divergence is None
    r = replay_robot_log(RunLog(bad), 2)   # robot 2 hears robots 1 and 3 (a ring)
    assert r.problem is None and r.divergence is not None
    d = r.divergence
    # robot 2 takes it at its next tick (42/30 s): the telemetry of that tick has another w2'
    # already (its w is sent before the tick integrates), its w differs from the tick after
    assert abs(d.t - 42 / 30) < 1e-9, d
    assert d.key.endswith("/agent/2/state") and d.field == "dw[1]", d
    assert abs(d.replayed - d.recorded - 1e-6) < 1e-9, d   # with kc2 = 1, w2' moves by the same millionth
    assert str(d).startswith("first divergence at t = 1.4 s on dgvf/paper-experiment-circle/agent/2/state: dw[1]")


def test_a_replay_says_which_input_is_missing(circle_log, tmp_path):
    path, _ = circle_log
    s = load(CIRCLE)
    gone = tmp_path / "gone.mcap"
    # the seq of message 10 moved away: the name the agent logged is no longer in the log
    altered(path, gone, P.Keys(s.name).coord(4), 10, lambda obj: obj.__setitem__("seq", 10**6))
    r = replay_robot_log(RunLog(gone), 0)
    assert not r.identical and r.divergence is None and r.compared > 10   # the same up to there
    assert r.problem is not None and "the message 10 of incarnation" in r.problem
    assert "agent/4/coord, which is not in the log" in r.problem


def test_a_message_its_channel_does_not_carry_is_named(circle_log, tmp_path):
    path, _ = circle_log
    s = load(CIRCLE)
    broken = tmp_path / "broken.mcap"
    altered(path, broken, P.Keys(s.name).coord(1), 5, lambda obj: obj.__setitem__("w", "not numbers"))
    with pytest.raises(LogError, match=r"broken\.mcap: the message on /agent/1/coord logged at [0-9.]+ is not"):
        replay_robot_log(RunLog(broken), 0)


# --- real runs (processes, a router, the recorder process) -------------------------------------


def token_up(endpoint: str, key: str) -> bool:
    """Whether a liveliness token is up (the monitor subscribed)."""
    from dgvf.runtime.net import open_session

    session = open_session("client", [endpoint])
    try:
        return any(r.ok is not None for r in session.liveliness().get(key, timeout=1.0))
    finally:
        session.close()


def summary_of(path: Path) -> dict:
    return json.loads(path.read_text())


@pytest.mark.fleet
def test_a_recorded_run_rebuilds_and_replays_and_goes_round_again(tmp_path):
    """`dgvf run` writes the log by default; the files validate and open as a bag; the monitor
    rebuilt from the log writes the live summary; each robot replays byte for byte; and
    `dgvf replay` onto a router is seen by a live monitor as the run it was."""
    env = run_env()
    out = tmp_path / "run"
    proc, live = dgvf_run([CIRCLE, "--duration", "6"], out, env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    log = out / "run.mcap"
    assert f"log: {log}" in proc.stdout
    s = load(CIRCLE)
    counts = check_files(log, s)
    assert set(counts) == {f"/robot{i}/pose" for i in range(s.count)} | {"/target/pose"}
    rebuilt = tmp_path / "rebuilt.json"
    r = subprocess.run([*DGVF, "monitor", "--from", str(log), "--summary", str(rebuilt), "--record",
                        str(tmp_path / "rebuilt.rrd")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert comparable(summary_of(rebuilt)) == comparable(live)
    assert (tmp_path / "rebuilt.rrd").stat().st_size > 10_000
    for i in range(s.count):
        r = subprocess.run([*DGVF, "replay", str(log), "--robot", str(i)], capture_output=True, text=True,
                           timeout=120)
        assert r.returncode == 0 and "every one the same, byte for byte" in r.stdout, (i, r.stdout, r.stderr)
    # onto a router at three times the pace, a monitor listening
    port = free_port()
    procs = Processes(env)
    try:
        procs.start(["router", "--listen", f"tcp/127.0.0.1:{port}"], tmp_path / "router.log")
        connect = ["--connect", f"tcp/127.0.0.1:{port}"]
        again = tmp_path / "again.json"
        monitor = procs.start(["monitor", "--scenario", CIRCLE, *connect, "--time-scale", "3", "--until", "6",
                               "--summary", str(again), "--no-status"], tmp_path / "monitor.log")
        assert wait_until(lambda: token_up(connect[1], f"dgvf/{s.name}/alive/monitor/monitor"), 30)
        r = subprocess.run([*DGVF, "replay", str(log), "--speed", "3", *connect], capture_output=True, text=True,
                           env=env, timeout=120)
        assert r.returncode == 0, r.stderr
        assert monitor.wait(60) == 0, (tmp_path / "monitor.log").read_text()
    finally:
        procs.stop()
    seen = summary_of(again)
    for k in ("status", "converged_at", "sim_time", "final"):
        assert seen[k] == live[k], k
    assert seen["messages"]["received"] == live["messages"]["received"]
    assert wait_until(lambda: processes_with(env) == [], 10), processes_with(env)


@pytest.mark.fleet
def test_a_directed_pinned_run_in_a_closed_network_replays_byte_for_byte(tmp_path):
    """--secure: the access control tells a publisher only of subscribers on its own keys, so
    the chain's last robot, whose coordination messages no robot hears, and every input log reach
    the recorder only because it subscribes to each key by name."""
    env = run_env()
    scenario, overrides = DIRECTED_PINNED
    proc, _ = dgvf_run([scenario, "--duration", "5", "--secure", *(a for o in overrides for a in ("--set", o))],
                       tmp_path, env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    log = RunLog(tmp_path / "run.mcap")
    for i in (0, 1, 8):   # led by the target, the middle and the end of the chain (heard by no one)
        r = replay_robot_log(log, i)
        assert r.identical and r.ticks > 100, (i, r)
    assert wait_until(lambda: processes_with(env) == [], 10), processes_with(env)
