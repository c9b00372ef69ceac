"""`dgvf sim`'s default trajectory, not only its final errors, against a converged reference.

For every paper scenario, the default integration must keep every robot within 1e-2 m of a
reference run of the same scenario at every recorded sample of its first 20 s. The references
(Dormand-Prince at an absolute local error of 1e-8 and at most 10 ms steps, checked converged to
1e-4 m by tightening them again) are stored in tests/golden/references.npz; the command that
records them, and why they hold on any machine, is in tests/golden/record_references.py.

Duration: the first 20 s of each run. The metre-scale transient is over by then in every paper
scenario (the largest deviations of the old defaults came at 0.3-3.3 s; converged_at is 5-21 s
and what is left at 20 s is millimetres), and on the path the remaining motion is the
feed-forward, which every integrator here follows to far below the bound.
"""

from __future__ import annotations

import numpy as np
import pytest
from golden import record_references as rec
from simcache import simulated, until

BOUND = 1e-2     # m, at every sample, every robot
REFERENCES = np.load(rec.OUT)


def test_every_paper_scenario_has_a_reference():
    assert len(rec.PAPER) == 5 and "paper-formation" in rec.PAPER
    assert sorted({k.split("/")[0] for k in REFERENCES.files}) == sorted(rec.PAPER)


@pytest.mark.parametrize("name", rec.PAPER)
def test_default_trajectory_is_within_1cm_of_the_reference_at_every_sample(name):
    ours = until(simulated(name), rec.DURATION)
    ref_times, ref = REFERENCES[f"{name}/times"], REFERENCES[f"{name}/positions"]
    assert np.array_equal(ours.times, ref_times)   # record times are step boundaries in both
    d = np.linalg.norm(ours.positions - ref, axis=2)
    j, i = np.unravel_index(np.argmax(d), d.shape)
    assert d[j, i] <= BOUND, f"{name}: robot {i} is {d[j, i]:.3g} m off the reference at t = {ours.times[j]}"
