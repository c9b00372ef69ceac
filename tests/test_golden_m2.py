"""Two behaviours compute exactly what they computed before the m-behaviour generalisation.

tests/golden/m2*.json were written by tests/golden/record_m2.py on the code of commit 80e7e7f (two
behaviours only), one file per kind of machine: a different libm or SIMD kernel changes the last
bits of sin and cos. The test takes the recording whose ``fingerprint`` (a digest of a few
transcendental functions) is this machine's, and then every float must be equal, bit for bit:
the generalised code keeps the arithmetic order of m = 2. On a machine with no recording the
scalar building blocks (single evaluations) are compared to a tolerance, and the runs are skipped
with the reason: adaptive steps amplify last-bit differences, and the recorded transients under
the old error control (relative to |phi|) then differ by percents, which no tolerance can tell
from a real change. To record a machine (a few minutes):

    git worktree add /tmp/m2 688599b && cd /tmp/m2 && PYTHONPATH=. python tests/golden/record_m2.py
    cp /tmp/m2/tests/golden/m2.json tests/golden/m2-FP.json   # FP: its "fingerprint"'s first 12 digits
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from golden import record_m2 as rec

RECORDINGS = [json.loads(p.read_text()) for p in sorted(Path(rec.OUT).parent.glob("m2*.json"))]
FINGERPRINT = rec.fingerprint()
_ours = [d for d in RECORDINGS if d["fingerprint"] == FINGERPRINT]
SAME_MACHINE = bool(_ours)
DATA = _ours[0] if _ours else RECORDINGS[0]
#: built-ins whose defaults changed since the recording, and the keys that restore the recorded
#: behaviour: paper-enclosing's target is pinned now (the paper's unpinned DGVF is the
#: recording), and the fast orbits are recorded at 40 Hz for smooth figures (record times are
#: step boundaries, so they change the steps).
RESTORE = {"paper-enclosing": ["target.leader=false", "integration.record_hz=10"],
           "paper-circumnavigation": ["integration.record_hz=10"]}
#: every case: `dgvf sim` now defaults to integration.accuracy = "trajectory" (Dormand-Prince with
#: an absolute local error for every model); the recording used the robot processes' stepping and
#: error control (split ROS2 / Dormand-Prince at atol + rtol |phi|), restored here explicitly.
#: (max_step is each scenario's own, unchanged: circumnavigation's file sets 0.004)
OLD_INTEGRATION = ["integration.accuracy=final", "integration.atol=1e-6", "integration.rtol=1e-2"]


def assert_same(ours, recorded, what):
    ours, recorded = np.asarray(ours, dtype=float), np.asarray(recorded, dtype=float)
    if SAME_MACHINE:
        same = ours.shape == recorded.shape and np.array_equal(ours, recorded)
        assert same, f"{what}: differs from the two-behaviour recording"
    else:
        assert np.allclose(ours, recorded, rtol=1e-6, atol=1e-9), f"{what} (other libm: to 1e-6)"


def require_recording():
    if not SAME_MACHINE:
        pytest.skip(f"no recording of whole runs for this machine's libm (fingerprint "
                    f"{FINGERPRINT[:12]}): see this file's docstring to record one")


def compare_summaries(ours: dict, recorded: dict, what: str):
    for key, value in recorded.items():
        if isinstance(value, dict):
            compare_summaries(ours[key], value, f"{what}.{key}")
        elif isinstance(value, float) or (isinstance(value, list) and value
                                          and isinstance(value[0], float)):
            assert_same(ours[key], value, f"{what}.{key}")
        else:  # runs are compared only where recorded (require_recording): counts too
            assert ours[key] == value, f"{what}.{key}: {ours[key]!r} != {value!r}"


def check_sim_case(case):
    require_recording()
    overrides = OLD_INTEGRATION + RESTORE.get(case["scenario"], []) + case["overrides"]
    ours = rec.sim_case(case["scenario"], overrides, case["duration"])
    what = f"{case['scenario']} {case['overrides']}"
    compare_summaries(ours["summary"], case["summary"], what)
    assert_same(ours["final_state"], case["final_state"], f"{what}: final state")
    assert ours["digests"] == case["digests"], f"{what}: recorded errors or trajectories differ"


@pytest.mark.parametrize("case", DATA["fast"], ids=lambda c: f"{c['scenario']}{c['overrides']}")
def test_short_runs_are_bit_for_bit(case):
    check_sim_case(case)


@pytest.mark.slow
@pytest.mark.parametrize("case", DATA["full"], ids=lambda c: f"{c['scenario']}{c['overrides']}")
def test_whole_runs_are_bit_for_bit(case):
    check_sim_case(case)


def test_scalar_building_blocks_are_bit_for_bit():
    """Field, rates, the split and Dormand-Prince steps and the robot process's fused step."""
    ours = rec.scalar_cases()
    assert len(ours) == len(DATA["scalar"])
    for j, (a, b) in enumerate(zip(ours, DATA["scalar"], strict=True)):
        assert a.keys() == b.keys()
        for key in b:
            flat_a = np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in
                                     (a[key] if isinstance(a[key], list) else [a[key]])])
            flat_b = np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in
                                     (b[key] if isinstance(b[key], list) else [b[key]])])
            assert_same(flat_a, flat_b, f"scalar case {j}: {key}")
