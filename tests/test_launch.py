"""`dgvf run`'s phases without a fleet (dgvf.runtime.launch.Launcher): what is refused or prepared
before anything starts, and the honest end (dgvf.runtime.outcome.finish). The phases with
processes are run by tests/test_runtime.py and tests/test_reliability.py."""

from __future__ import annotations

import json

import pytest

from dgvf.core.scenario import load
from dgvf.runtime.launch import Launcher, RunOptions
from dgvf.runtime.outcome import EXIT_COMPLETED, EXIT_FAILED, EXIT_INTERRUPTED, finish
from dgvf.runtime.supervisor import Supervisor

CIRCLE = "paper-experiment-circle"


def test_a_router_restart_with_an_existing_router_is_refused_before_anything_starts(tmp_path):
    restart = "faults.schedule=[{kind='router_restart', at=5.0, duration=2.0}]"
    launcher = Launcher(CIRCLE, [restart], RunOptions(router="tcp/127.0.0.1:7447", out_dir=str(tmp_path / "out")))
    with pytest.raises(SystemExit, match=r"restarts the router.*drop --router"):
        launcher.plan()
    assert not (tmp_path / "out").exists()   # nothing was made


def test_the_plan_prepares_the_output_and_what_every_child_is_given(tmp_path):
    out = tmp_path / "out"
    (out / "state").mkdir(parents=True)
    (out / "state" / "agent-0.state").write_bytes(b"an earlier run's")
    (out / "summary.json").write_text("{}")
    launcher = Launcher(CIRCLE, ["gains.kc1=2.0"], RunOptions(duration=12.0, time_scale=2.0, delay_ms=50.0,
                                                             out_dir=str(out), secure=True, plant="external"))
    launcher.plan()
    assert launcher.s.spec.duration == 12.0 and launcher.s.spec.plant.kind == "external"
    assert launcher.s.spec.faults.delay.time_ms == 50.0
    assert (out / "logs").is_dir() and not (out / "summary.json").exists()
    assert list((out / "state").iterdir()) == []                      # no stale state to resume from
    assert launcher.endpoint == f"tls/localhost:{launcher.port}"      # the certificate's name
    assert (out / "credentials" / "router.json5").is_file() and (out / "credentials" / "agent-4.key").is_file()
    args = launcher.child_args()
    assert args[args.index("--connect") + 1] == launcher.endpoint
    assert args[args.index("--time-scale") + 1] == "2.0"
    assert args[args.index("--credentials") + 1] == str(out / "credentials")
    sets = [args[j + 1] for j, a in enumerate(args) if a == "--set"]
    assert sets[0] == "gains.kc1=2.0" and "duration=12.0" in sets and "plant.kind=external" in sets


KILL_START = {"index": 0, "kind": "kill", "phase": "start", "planned": 30.0}


@pytest.mark.parametrize("monitor_status, interrupted, alive, samples, not_executed, expected, code", [
    ("completed", False, 5, 300, [], "completed", EXIT_COMPLETED),
    ("failed", False, 5, 300, [], "failed", EXIT_FAILED),   # the monitor's own verdict (a robot missing at the end)
    ("completed", False, 4, 300, [], "failed", EXIT_FAILED),  # a robot not running when the run ended
    ("completed", True, 5, 300, [], "interrupted", EXIT_INTERRUPTED),
    # a monitor that believed a forged, earlier epoch ended the run early and called it complete
    ("completed", False, 5, 300, [KILL_START], "failed", EXIT_FAILED),
    ("completed", False, 5, 120, [], "failed", EXIT_FAILED),
])
def test_the_end_is_honest(tmp_path, capsys, monitor_status, interrupted, alive, samples, not_executed,
                           expected, code):
    s = load(CIRCLE)
    assert s.planned_samples(60.0) == 300   # 5 Hz telemetry
    summary = tmp_path / "summary.json"
    summary.write_text(json.dumps({"scenario": s.name, "robots": 5, "sim_time": 60.0, "status": monitor_status,
                                   "final": {"path_error_max": 1e-4, "coord_error_max": [0.0, 1e-4]},
                                   "tolerances": {"path": 5e-3, "coord": 1e-2}, "converged_at": 5.2,
                                   "samples": {"total": samples, "complete": samples}}))
    sup = Supervisor(tmp_path, {})
    sup.history.append({"t": 3.0, "process": "agent-4", "event": "died", "exit_code": -9, "pid": 123})
    assert finish(s, summary, "rec.rrd", None, tmp_path, sup, [], {f"agent-{i}" for i in range(alive)},
                  interrupted, not_executed) == code
    data = json.loads(summary.read_text())
    assert data["status"] == expected and data["processes"]["faults_not_executed"] == not_executed
    out, err = capsys.readouterr()
    assert ("fault 0 (kill) start planned at t = 30.0 s" in err) == bool(not_executed and not interrupted)
    assert ("closed 120 of the 300 samples" in err) == (samples == 120)
    died = data["processes"]["died"]
    assert died[0] == "agent-4 (pid 123) exit code -9 at t = 3.0 s"
    assert ("not running at the end: agent-4" in died) == (alive == 4 and not interrupted)
    assert f"{s.name}: {expected}" in out


def test_no_summary_is_a_failure_that_says_where_to_look(tmp_path, capsys):
    s = load(CIRCLE)
    sup = Supervisor(tmp_path, {})
    assert finish(s, tmp_path / "none.json", "rec.rrd", None, tmp_path, sup, [], set(), False) == EXIT_FAILED
    assert "monitor.log" in capsys.readouterr().err


def test_the_injector_knows_what_it_did_not_execute():
    from dgvf.runtime.injector import Injector
    from dgvf.runtime.schedule import windows

    s = load(CIRCLE, ["faults.schedule=[{kind='kill', at=10.0, duration=3.0, robots=[2]}, "
                      "{kind='target_blackout', at=40.0, duration=30.0}]"])
    inj = Injector(windows(s.spec.faults), sup=None, publish=None, say=None)
    assert [(a["index"], a["phase"], a["planned"]) for a in inj.not_executed(60.0)] == \
        [(0, "start", 10.0), (0, "heal", 13.0), (1, "start", 40.0)]   # a heal after the end is not owed
