"""`dgvf sim`'s default trajectory, not only its final errors, against a converged reference.

For every paper scenario, the default integration must keep every robot within 1e-2 m of a
reference run of the same scenario at every recorded sample. The reference is the same simulator
with Dormand-Prince at an absolute local error of 1e-8 and at most 10 ms steps (4 ms where the
scenario's own max_step is smaller); `test_the_reference_is_converged` checks that tightening it
again (1e-9, half the step) moves no robot by more than 1e-4 m, so the reference is converged to
far better than the bound (over the first 6 s, where the transient is).

Duration: the first 20 s of each run. The metre-scale transient is over by then in every paper
scenario (the largest deviations of the old defaults came at 0.3-3.3 s; converged_at is 5-21 s
and what is left at 20 s is millimetres), and on the path the remaining motion is the
feed-forward, which every integrator here follows to far below the bound.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from dgvf.core.scenario.build import builtin_names, load
from dgvf.core.sim import simulate

PAPER = [name for name in builtin_names() if name.startswith("paper-")]
DURATION = 20.0
#: the convergence of the reference is checked over the transient, where the deviations are
#: (0.3-3.3 s above): the tighter run is the costliest of the file
CONVERGED_DURATION = 6.0
BOUND = 1e-2     # m, at every sample, every robot
#: the costly references (tens of seconds each) run with the slow tests
SLOW = {"paper-enclosing", "paper-circumnavigation"}


def reference_overrides(name: str, atol: float, step: float) -> list[str]:
    own = load(name).spec.integration.max_step
    return ["integration.accuracy=trajectory", f"integration.trajectory_atol={atol:g}",
            f"integration.max_step={min(own, step):g}"]


@cache
def positions(name: str, overrides: tuple[str, ...] = (), duration: float = DURATION) -> tuple[np.ndarray, np.ndarray]:
    r = simulate(load(name, list(overrides)), duration, full_record=True)
    return r.times, r.positions      # (T,), (T, N, n)


def reference(name: str):
    return positions(name, tuple(reference_overrides(name, 1e-8, 0.01)))


def deviation(a, b) -> tuple[float, float, int]:
    """max over samples and robots of |x_a - x_b| (m), and where: (value, t index, robot)."""
    d = np.linalg.norm(a - b, axis=2)
    j, i = np.unravel_index(np.argmax(d), d.shape)
    return float(d[j, i]), int(j), int(i)


def test_every_paper_scenario_is_covered():
    assert len(PAPER) == 5 and "paper-formation" in PAPER


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n
                                  for n in PAPER])
def test_default_trajectory_is_within_1cm_of_the_reference_at_every_sample(name):
    times, ours = positions(name)
    ref_times, ref = reference(name)
    assert np.array_equal(times, ref_times)   # record times are step boundaries in both
    worst, j, i = deviation(ours, ref)
    assert worst <= BOUND, f"{name}: robot {i} is {worst:.3g} m off the reference at t = {times[j]}"


@pytest.mark.slow
@pytest.mark.parametrize("name", PAPER)
def test_the_reference_is_converged(name):
    ref_times, ref = reference(name)
    times, tighter = positions(name, tuple(reference_overrides(name, 1e-9, 0.005)), CONVERGED_DURATION)
    assert times[-1] == pytest.approx(CONVERGED_DURATION) and np.array_equal(times, ref_times[:len(times)])
    worst, _, _ = deviation(ref[:len(times)], tighter)
    assert worst <= 1e-2 * BOUND, f"{name}: the reference moved by {worst:.3g} m"
