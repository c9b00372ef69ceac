import pytest

from dgvf.core.scenario.build import builtin_names, load
from dgvf.core.scenario.check import analyse


@pytest.mark.parametrize("name", builtin_names())
def test_built_in_scenarios_check_clean(name):
    assert analyse(load(name)).warnings == []


def test_a_step_too_large_for_the_gains_is_reported():
    report = analyse(load("paper-circumnavigation", ["integration.max_step=0.05"]))
    assert any("max_step = 0.05 s is above the explicit stability limit" in w for w in report.warnings)


def test_slow_coordination_and_held_values_are_reported():
    report = analyse(load("paper-formation", ["gains.kc1=0.01", "network.prediction=none"]))
    assert any("coordination is slow" in w for w in report.warnings)
    assert any("prediction = none" in w for w in report.warnings)
