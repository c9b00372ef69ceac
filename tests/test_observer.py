"""The monitor's samples: when one is complete, and when silence closes it."""

from __future__ import annotations

import math

from dgvf.agent.main import Agent
from dgvf.core.scenario import load
from dgvf.monitor.observer import Observer

WALL0 = 1.7e9


def test_a_sample_waits_for_a_staggered_robot_that_reports_late_in_a_slow_period():
    """At 0.5 Hz the last of five staggered robots stamps tick k 1.6 s after the grid, later than
    the 1 s of silence that otherwise closes a sample: the sample must wait for it."""
    s = load("paper-experiment-circle", ["network.rate_hz=0.5", "network.telemetry_hz=0.5", "network.stagger=true"])
    T, n = 1.0 / s.spec.network.rate_hz, s.count
    agents = [Agent(s, i, 1.0) for i in range(n)]
    obs = Observer(s)
    k, t = 1, 2.0
    obs.start_clock(t)                            # samples from tick k on
    for i, agent in enumerate(agents):
        agent.start(WALL0, 0)
        agent.estimator.update(t, tuple(s.target_motion.position(t)))
        now = t + i / n * T                     # the simulated time robot i reports tick k
        obs.start_clock(now)
        obs.add_state(agent.state_payload(k, t, 1.7e9), f"dgvf/{s.name}/agent/{i}/state")
        ready = obs.ready(t_now=now)
        if i < n - 1:
            assert ready == [], (i, now)          # still waiting for robots n - 1, ...
    assert len(ready) == 1 and ready[0].complete and sorted(ready[0].states) == list(range(n))


# --- sampling and the summary's status rules, on hand-made telemetry ------------------------------

from dgvf.monitor.main import Monitor  # noqa: E402
from dgvf.runtime import protocol as P  # noqa: E402

CIRCLE = "paper-experiment-circle"   # 30 Hz, telemetry at 5 Hz: ticks 0, 6, 12, ... report


def telemetry(s, i: int, k: int, inc: int = 1) -> bytes:
    """Robot i's telemetry for tick k, at its start state."""
    T, n, y = 1.0 / s.spec.network.rate_hz, s.n, s.initial_state(i)
    return P.encode(P.State(P.VERSION, i, inc, k, k * T, WALL0 + k * T, list(y[:n]), y[n], list(y[n + 1:]),
                            list(s.speeds), 2, 1, False, False, 0))


def report(obs, s, k: int, robots, inc: int = 1) -> None:
    for i in robots:
        obs.add_state(telemetry(s, i, k, inc), f"dgvf/{s.name}/agent/{i}/state")


def test_a_sample_with_a_robot_missing_closes_incomplete_once_newer_samples_show_it_is_not_coming():
    s = load(CIRCLE)
    obs = Observer(s)
    report(obs, s, 0, [0, 1, 3, 4])              # robot 2 is late
    assert obs.ready() == []                     # it may still come
    report(obs, s, 6, range(5))
    assert obs.ready() == []                     # one newer sample: still waiting
    report(obs, s, 12, range(5))
    first, second, third = obs.ready()           # two newer ones: tick 0 will stay incomplete
    assert (first.tick, first.complete, sorted(first.states)) == (0, False, [0, 1, 3, 4])
    missing = [e for e, (a, b) in enumerate(s.graph.edges) if 2 in (a, b)]
    assert math.isnan(first.path[2]) and all(math.isnan(c[e]) for c in first.coord for e in missing)
    assert not any(math.isnan(c[e]) for c in first.coord for e in range(len(s.graph.edges)) if e not in missing)
    assert second.complete and third.complete
    report(obs, s, 0, [2])                       # far too late: never reopens a closed sample
    assert obs.ready(final=True) == []
    summary = obs.summary()
    assert summary["samples"] == {"total": 3, "complete": 2} and summary["agents"]["reporting"] == 5


def test_by_the_clock_a_tick_nobody_reported_is_an_empty_sample():
    s = load(CIRCLE)
    obs = Observer(s)
    obs.start_clock(0.0)
    report(obs, s, 0, range(5))
    assert [x.tick for x in obs.ready(t_now=0.01)] == [0]
    closed = obs.ready(t_now=0.41 + obs.grace)   # ticks 6 and 12 (0.2 s, 0.4 s) are overdue
    assert [(x.tick, len(x.states), x.complete) for x in closed] == [(6, 0, False), (12, 0, False)]


def test_a_late_final_sample_is_waited_for_and_decides_the_status():
    """The run's end: the sample at `until` must be complete for the run to be completed."""
    s = load(CIRCLE, ["duration=0.4"])
    for late, status in ((False, "completed"), (True, "failed")):
        mon = Monitor(s, until=0.4, say=lambda text: None)
        obs = mon.obs
        obs.start_clock(0.45)                                   # the monitor learned the epoch now
        for k in (0, 6):
            report(obs, s, k, range(5))
        report(obs, s, 12, range(4) if late else range(5))
        closed = obs.ready(t_now=0.45)
        assert any(x.tick == 12 for x in closed) is not late    # a late robot's sample waits ...
        if late:                                                # ... until the clock says it is not coming
            closed = obs.ready(t_now=0.45 + obs.grace)
        mon.finished = any(x.t >= 0.4 - 1e-9 for x in closed)  # as Monitor.wake sets it
        assert mon.finish(stopped=False) == status
        assert obs.last.tick == 12 and obs.last.complete is not late
    gone = Monitor(s, until=0.4, say=lambda text: None)
    gone.gave_up = True                           # no telemetry by the end
    assert gone.finish(stopped=False) == "failed"
    assert Monitor(s, until=0.4, say=lambda text: None).finish(stopped=True) == "interrupted"


def test_a_restarted_robot_is_one_restart_told_by_its_incarnation():
    s = load(CIRCLE)
    obs = Observer(s)
    report(obs, s, 0, range(5))
    assert obs.add_state(telemetry(s, 2, 6, inc=9), f"dgvf/{s.name}/agent/2/state") == \
        "agent 2 restarted (new incarnation 00000009)"
    report(obs, s, 6, [0, 1, 3, 4])
    report(obs, s, 12, range(5), inc=1)
    obs.add_state(telemetry(s, 2, 18, inc=9), f"dgvf/{s.name}/agent/2/state")
    obs.ready(final=True)
    summary = obs.summary()
    # robot 2 went back to incarnation 1 at tick 12 and to 9 again at 18: each change is a restart
    assert summary["agents"]["restarted"] == {"2": 3} and summary["agents"]["restarts"] == 3
    assert [e["text"] for e in summary["events"]].count("agent 2 restarted (new incarnation 00000009)") == 2


def test_a_fault_is_reported_as_executed_only_when_the_launcher_said_so_and_each_event_counts_once():
    s = load(CIRCLE, ["faults.schedule=[{kind='kill', at=10.0, duration=3.0, robots=[2]}]"])
    obs = Observer(s)
    [fault] = obs.summary()["faults"]
    assert fault["planned"] == [10.0, 13.0] and fault["started_at"] is None and fault["healed_at"] is None
    start = P.encode(P.Event(P.VERSION, 10.02, WALL0, 0, "kill", "start", [2], "fault 0 starts: kill"))
    assert obs.add_event(start) == "fault 0 starts: kill"
    assert obs.add_event(start) is None   # the launcher's repeat: neither recorded nor counted again
    stranger = P.encode(P.Event(P.VERSION, 11.0, WALL0, 7, "kill", "start", [1], "fault 7 starts: kill"))
    assert obs.add_event(stranger) is None  # no fault 7 in the schedule
    [fault] = obs.summary()["faults"]
    assert fault["started_at"] == 10.02 and fault["healed_at"] is None and fault["recovery_s"] is None
    assert len(obs.events) == 1


def test_with_the_run_key_a_strangers_events_change_nothing_and_are_counted():
    """A stranger's early heal and invented fault (they once moved a 1.6 s recovery to 3.9 s and
    added faults to the summary) are refused by a monitor that has the run key."""
    from dgvf.runtime import signing

    key = bytes.fromhex(signing.new_key())
    s = load(CIRCLE, ["faults.schedule=[{kind='kill', at=10.0, duration=3.0, robots=[2]}]"])
    obs = Observer(s, run_key=key)
    start = P.Event(P.VERSION, 10.02, WALL0, 0, "kill", "start", [2], "fault 0 starts: kill")
    early_heal = P.Event(P.VERSION, 10.5, WALL0, 0, "kill", "heal", [2], "fault 0 heals: kill")
    assert obs.add_event(P.encode(early_heal)) is None
    assert obs.add_event(P.encode(P.signed_event(start, s.name, key))) == "fault 0 starts: kill"
    [fault] = obs.summary()["faults"]
    assert fault["started_at"] == 10.02 and fault["healed_at"] is None
    assert obs.summary()["messages"]["rejected_at_monitor"] == {"not from the launcher": 1}
