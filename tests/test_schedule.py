"""The fault schedule: windows, who cuts whom, and what `dgvf check` says about it."""

import pytest

from dgvf.core.scenario import ScenarioError, load
from dgvf.core.scenario.check import analyse
from dgvf.runtime.schedule import LinkSchedule, cuts, target_cuts, windows

HALVES = "faults.schedule=[{kind='partition', at=10.0, duration=5.0, groups=[[0,1,2,3,4],[5,6,7,8,9]]}]"


def test_a_partition_cuts_only_links_between_its_groups_and_only_in_its_window():
    s = load("paper-enclosing", [HALVES])
    ws = windows(s.spec.faults)
    assert cuts(ws, 0, 5) and cuts(ws, 9, 4) and not cuts(ws, 0, 4) and not cuts(ws, 5, 9)
    sched = LinkSchedule(ws, 0, 5, seed=0, time_scale=1.0)
    assert [sched.cut(t) for t in (9.99, 10.0, 14.99, 15.0)] == [False, True, True, False]
    assert not LinkSchedule(ws, 0, 5, 0, 1.0, network=False).cut(12.0)  # made in the network instead
    facts = dict(analyse(s).facts)
    assert "cuts 50 links from t = 10 s to t = 15 s; the graph is split" in facts["faults.schedule[0]"]


def test_isolation_cuts_a_robot_from_everyone_and_from_the_target():
    s = load("paper-experiment-circle", ["faults.schedule=[{kind='isolate', at=5.0, robots=[2]}]"])
    ws = windows(s.spec.faults)
    assert cuts(ws, 2, 1) and cuts(ws, 1, 2) and not cuts(ws, 0, 1)
    assert target_cuts(ws, 2) and not target_cuts(ws, 3)
    assert ws[0].end == float("inf") and ws[0].describe() == "isolate robots 2 to the end"


def test_a_link_window_impairs_only_during_the_window():
    s = load("paper-experiment-circle", ["faults.schedule=[{kind='link', at=5.0, duration=2.0, to=[0], "
                                         "loss={percent=100.0}, delay={time_ms=50.0}}]"])
    ws = windows(s.spec.faults)
    sched = LinkSchedule(ws, 0, 1, seed=1, time_scale=1.0)
    assert sched.impairment(4.9) is None and sched.impairment(6.0).admit(0.0) == []
    assert LinkSchedule(ws, 1, 0, 1, 1.0).empty
    delay_only = LinkSchedule(ws, 0, 1, 1, 1.0, network=False).impairment(6.0)  # loss is the network's job
    assert delay_only.spec.loss is None and delay_only.admit(0.0) == [pytest.approx(0.05)]


@pytest.mark.parametrize("entry, key, text", [
    ("{kind='kill', at=5.0, robots=[7]}", "faults.schedule[0].robots", "robot 7 does not exist"),
    ("{kind='partition', at=5.0, groups=[[0, 1], [1, 2]]}", "faults.schedule[0].groups[1]", "two groups"),
    ("{kind='pause', at=90.0, robots=[1]}", "faults.schedule[0].at", "after the end of the run"),
    ("{kind='link', at=1.0, reorder={percent=5.0}}", "faults.schedule[0].reorder", "needs a delay"),
    ("{kind='meteor', at=1.0}", "faults.schedule[0].kind", "expected one of: partition, isolate"),
])
def test_bad_schedules_are_refused_with_the_key(entry, key, text):
    with pytest.raises(ScenarioError) as e:
        load("paper-experiment-circle", [f"faults.schedule=[{entry}]"])
    assert e.value.key == key and text in e.value.message
