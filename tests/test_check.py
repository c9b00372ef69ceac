import pytest

from dgvf.core.scenario import builtin_names, load
from dgvf.core.scenario.check import analyse


@pytest.mark.parametrize("name", builtin_names())
def test_built_in_scenarios_check_clean(name):
    assert analyse(load(name)).warnings == []


def test_a_step_too_large_for_the_gains_is_reported():
    report = analyse(load("paper-circumnavigation", ["integration.max_step=0.05"]))
    limit = "max_step = 0.05 s is above the explicit stability limit"
    assert any(limit in w for w in report.warnings)


def test_slow_coordination_and_held_values_are_reported():
    report = analyse(load("paper-formation", ["gains.kc1=0.01", "network.prediction=none"]))
    assert any("coordination is slow" in w for w in report.warnings)
    assert any("prediction = none" in w for w in report.warnings)


def test_behaviours_directed_graphs_and_the_leader_are_reported():
    facts = dict(analyse(load("enclosing-wave")).facts)
    assert "m = 3" in facts["behaviours"] and "w3 wave (w*' = 1.2, kc = 5)" in facts["behaviours"]
    assert "max |f3'| = 3" in facts["group ring"]
    assert "heard by every robot (kc_L = 5)" in facts["leader"]
    chain = dict(analyse(load("table1-case1", ['graph={type="path", directed=true}',
                                               "target.leader={robots=[0]}"])).facts)
    assert "8 directed edges" in chain["graph"]
    assert "spanning tree from robot(s) 0" in chain["graph"]
    assert "heard by robots 0 " in chain["leader"]
    assert "leader" not in dict(analyse(load("paper-enclosing", ["target.leader=false"])).facts)
