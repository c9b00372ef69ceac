"""Faults in lock step (dgvf.runtime.lockstep): injected delay and loss, partitions, the schedule's
process faults and a live reconfiguration, on the real agent, target and monitor loops. What is
checked is the control and the arithmetic of the summary (losses counted, recovery measured from
each heal, a restarted robot resuming and learning the formation); that real signals, processes
and a real router do the same is checked by tests/test_reliability.py."""

from __future__ import annotations

import numpy as np

from dgvf.runtime import protocol
from dgvf.runtime.lockstep import Lockstep

CIRCLE = "paper-experiment-circle"


def within(summary: dict, fleet: Lockstep) -> tuple[np.ndarray, np.ndarray]:
    """(sample times, whether each sample was complete and within tolerance)."""
    series, tol = fleet.monitor.obs.series, summary["tolerances"]
    return np.array(series.t), np.array(series.within(tol["path"], tol["coord"]))


def test_delay_and_loss_are_injected_and_the_experiment_still_converges():
    fleet = Lockstep(CIRCLE, ["duration=30", "faults.delay={time_ms=100, jitter_ms=20}", "faults.loss={percent=20}"])
    summary = fleet.run()
    assert summary["status"] == "completed" and summary["converged_at"] is not None, summary["final"]
    assert summary["final"]["path_error_max"] <= 0.01
    assert max(summary["final"]["coord_error_max"]) <= 0.02
    m = summary["messages"]
    assert 0.17 < m["dropped_by_faults"] / m["received"] < 0.23   # ~4300 arrive: 20 +- 1.8 % at three sigma
    assert 100.0 <= m["latency_ms"]["p50"] <= 200.0              # 100 +- 20 ms, then held until a tick


def test_a_partition_of_the_enclosing_fleet_heals():
    """paper-enclosing's complete graph cut into two halves of five robots for 10 s: every message
    across the cut and none within a half is dropped, and the fleet is back within 10 s."""
    cut = "faults.schedule=[{kind='partition', at=24.0, duration=10.0, groups=[[0,1,2,3,4],[5,6,7,8,9]]}]"
    fleet = Lockstep("paper-enclosing", ["duration=48", cut])
    summary = fleet.run()
    assert summary["status"] == "completed"
    (fault,) = summary["faults"]
    assert fault["kind"] == "partition" and fault["healed_at"] == 34.0
    assert fault["recovery_s"] is not None and fault["recovery_s"] <= 10.0, fault
    rate = fleet.s.spec.network.rate_hz
    links = summary["messages"]["links"]
    for k, v in links.items():
        src, dst = (int(i) for i in k.split("->"))
        if (src < 5) != (dst < 5):   # the 10 s of the cut, to within the ticks at its ends
            assert abs(v["dropped_by_faults"] - 10 * rate) <= 2, (k, v)
            assert v["received"] > v["dropped_by_faults"]        # and they carry again
        else:
            assert v["dropped_by_faults"] == 0, (k, v)
    assert len([k for k in links if (int(k[0]) < 5) != (int(k.split("->")[1]) < 5)]) == 50
    assert summary["final"]["path_error_max"] <= summary["tolerances"]["path"]
    assert summary["converged_at"] is not None and summary["converged_at"] < 34.0 + fault["recovery_s"] + 1e-9


SCHEDULE = ("faults.schedule=["
            "{kind='kill', at=8.0, duration=3.0, robots=[2]},"
            "{kind='pause', at=20.0, duration=5.0, robots=[4]},"
            "{kind='router_restart', at=33.0, duration=3.0},"
            "{kind='target_blackout', at=45.0, duration=5.0}]")


def test_process_faults_heal_and_each_recovery_counts_from_its_heal():
    """A killed robot resumes from its state file and rejoins, a paused one skips the ticks it
    slept through and catches up, a router restart takes every token and message away for 3 s,
    a blackout of the target stops its poses: each is back within tolerance within a few
    seconds of its heal, and only the killed robot counts as a restart."""
    fleet = Lockstep(CIRCLE, ["duration=60", SCHEDULE])
    summary = fleet.run()
    assert summary["status"] == "completed"
    faults = {f["kind"]: f for f in summary["faults"]}
    assert set(faults) == {"kill", "pause", "router_restart", "target_blackout"}
    for f in faults.values():
        assert f["started_at"] is not None and f["healed_at"] is not None, f
        assert f["recovery_s"] is not None and f["recovery_s"] <= 5.0, f
    assert summary["agents"]["restarts"] == 1 and summary["agents"]["restarted"] == {"2": 1}
    assert any("resumed at x = (" in line for line in fleet.logs["agent-2"])   # not from its start pose
    assert fleet.agents[4].skipped >= 5 * 30 - 2                             # slept through 5 s at 30 Hz
    t, ok = within(summary, fleet)
    for start in (8.0, 20.0, 33.0, 45.0):   # converged before each fault
        assert ok[(t > start - 2.0) & (t < start)].all(), start
    assert not ok[(t > 9.0) & (t < 11.0)].any()          # robot 2 is gone: no sample is complete
    # a router restart is silence, not a restart of every agent: incarnations are unchanged
    assert summary["messages"]["guard_events"] == 0


def test_a_live_reconfiguration_switches_every_robot_at_one_tick_and_a_restarted_agent_learns_it():
    """From evenly spaced robots to uneven spacing at t ~ 10 s: every agent switches at the same
    tick, the fleet is within tolerance of the new offsets a few seconds later, and robot 2,
    killed at 20 s and started again at 22 s, learns the new formation from the launcher (else
    the fleet would settle between the two)."""
    uneven = "groups[0].w2_offset=[0.0, 0.8, 1.6, 3.4, 4.6]"
    fleet = Lockstep(CIRCLE, ["duration=36", "faults.schedule=[{kind='kill', at=20.0, duration=2.0, robots=[2]}]"])
    sent = []
    fleet.script.at(10.0, lambda: sent.append(fleet.command([uneven])))
    summary = fleet.run()
    assert summary["status"] == "completed"
    (msg,) = sent
    [rc] = summary["reconfigurations"]
    assert rc["seq"] == 1 and rc["overrides"] == [uneven] and rc["robots_not_switched"] == []
    assert abs(rc["applied_at"] - msg.t_apply) < 1e-3 and 10.0 < msg.t_apply < 12.0   # (rounded to ms)
    assert rc["time_to_formation_s"] is not None and rc["time_to_formation_s"] < 8.0, rc
    tick = round(msg.t_apply * 30)
    for i in range(5):
        applied = [line for line in fleet.logs[f"agent-{i}"] if "reconfiguration 1 applied" in line]
        assert applied and all(f"(tick {tick})" in line or i == 2 for line in applied), applied
    assert len([line for line in fleet.logs["agent-2"] if "reconfiguration 1 applied" in line]) == 2
    t, ok = within(summary, fleet)
    assert ok[(t >= 7.0) & (t < msg.t_apply)].all()                    # converged, evenly spaced
    assert not ok[(t >= msg.t_apply) & (t < msg.t_apply + 0.5)].any()  # the references changed at once
    assert ok[(t >= rc["back_within_tolerance_at"]) & (t < 20.0)].all()  # the new formation, held
    [fault] = summary["faults"]
    assert fault["recovery_s"] is not None and ok[t >= fault["back_within_tolerance_at"]].all()


def test_overlapping_nested_and_back_to_back_faults_each_have_their_recovery():
    """A router restart overlapped by a partition, a kill inside a partition, a kill followed at
    once by a pause: each fault's recovery is the first time after its own heal from which the
    fleet stays within tolerance until a later fault starts, whatever the others do (the first
    and the fifth were reported as never when the search stopped at the next fault's start)."""
    schedule = ("faults.schedule=["
                "{kind='router_restart', at=8.0, duration=4.0},"
                "{kind='partition', at=9.0, duration=6.0, groups=[[0,1],[2,3,4]]},"
                "{kind='partition', at=22.0, duration=8.0, groups=[[0,1,2],[3,4]]},"
                "{kind='kill', at=24.0, duration=2.0, robots=[4]},"
                "{kind='kill', at=38.0, duration=3.0, robots=[1]},"
                "{kind='pause', at=41.0, duration=3.0, robots=[3]}]")
    fleet = Lockstep(CIRCLE, ["duration=54", schedule])
    summary = fleet.run()
    assert summary["status"] == "completed"
    faults = summary["faults"]
    assert [f["kind"] for f in faults] == ["router_restart", "partition", "partition", "kill", "kill", "pause"]
    for f in faults:
        assert f["back_within_tolerance_at"] is not None and f["recovery_s"] <= 8.0, f
    back = [f["back_within_tolerance_at"] for f in faults]
    assert back[0] == back[1] and back[0] > faults[1]["healed_at"]  # overlapping: back together
    assert faults[3]["healed_at"] < back[3] < faults[2]["healed_at"] <= back[2]  # nested: back while still cut
    assert faults[5]["started_at"] < back[4] <= back[5]  # back to back: found after the next one began
    t, ok = within(summary, fleet)
    for f in faults:  # held until a later fault starts
        later = min((g["started_at"] for g in faults if g["started_at"] > f["back_within_tolerance_at"]), default=99)
        assert ok[(t >= f["back_within_tolerance_at"]) & (t < later)].all(), f


def test_a_churner_on_a_live_robots_key_changes_nothing_and_a_real_restart_still_counts():
    """A stranger publishes on robot 2's key at the control rate from 8 to 18 s, every message a
    fresh incarnation with w2 + 1 (in range, so once believed: the fleet was moved 100 times off
    its tolerance). Every one is refused while robot 2 speaks; robot 2, killed at 20 s and back
    at 23 s, is believed again and counted as one change of incarnation by each receiver."""
    fleet = Lockstep(CIRCLE, ["duration=32", "faults.schedule=[{kind='kill', at=20.0, duration=3.0, robots=[2]}]"])
    s, sent = fleet.s, []

    def churn(k: int) -> None:
        t = 8.0 + k / 30.0
        w = [s.speeds[m] * t + s.references(2)[m] for m in range(s.m)]
        w[1] += 1.0
        msg = protocol.Coord(protocol.VERSION, 2, 1_000_000 + k, 0, t, fleet.clock.now(), w)
        fleet.bus.put(fleet.keys.coord(2), protocol.encode(msg))
        sent.append(k)

    for k in range(300):
        fleet.script.at(8.0 + k / 30.0, lambda k=k: churn(k))
    summary = fleet.run()
    assert summary["status"] == "completed" and len(sent) == 300
    m = summary["messages"]
    receivers = s.graph.out_neighbours[2]
    assert m["rejected_by_reason"]["incarnation still speaking"] == 300 * len(receivers)
    assert m["incarnations"] == len(receivers)          # the kill's restart, once per receiver
    t, ok = within(summary, fleet)
    assert ok[(t >= 7.0) & (t < 20.0)].all()            # converged, and the churn moved nothing
    [fault] = summary["faults"]
    assert fault["recovery_s"] is not None and ok[t >= fault["back_within_tolerance_at"]].all()
