"""Two behaviours compute exactly what they computed before the m-behaviour generalisation.

tests/golden/m2*.json were written by tests/golden/record_m2.py on the code of commit 80e7e7f (two
behaviours only), one file per kind of machine: a different libm or SIMD kernel changes the last
bits of sin and cos. The test takes the recording whose ``fingerprint`` (a digest of a few
transcendental functions) is this machine's, and then every float must be equal, bit for bit:
the generalised code keeps the arithmetic order of m = 2.

On a machine with no recording of its own, every number is compared instead with the recordings
to a stated tolerance: SPREAD times the spread the recorded machines show among themselves at that
number, plus 1e-9 relative (the array digests, which only bits can match, are left out). Where the
recorded machines agree to the last bits (most cases) that is a tight check; where adaptive steps
amplify last-bit differences (paper-circumnavigation's transients under the old error control
differ by percents between two libms) it is as loose as the machines are. To record a machine
(a few minutes):

    git worktree add /tmp/m2 688599b && cd /tmp/m2 && PYTHONPATH=. python tests/golden/record_m2.py
    cp /tmp/m2/tests/golden/m2.json tests/golden/m2-FP.json   # FP: its "fingerprint"'s first 12 digits
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from golden import record_m2 as rec

RECORDINGS = [json.loads(p.read_text()) for p in sorted(Path(rec.OUT).parent.glob("m2*.json"))]
FINGERPRINT = rec.fingerprint()
_ours = [d for d in RECORDINGS if d["fingerprint"] == FINGERPRINT]
SAME_MACHINE = bool(_ours)
DATA = _ours[0] if _ours else RECORDINGS[0]
SPREAD = 10.0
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


def recorded(kind: str, case: dict) -> list[dict]:
    """The case as every recording has it (the same scenario, overrides and duration)."""
    key = (case["scenario"], case["overrides"], case["duration"])
    return [c for d in RECORDINGS for c in d[kind] if (c["scenario"], c["overrides"], c["duration"]) == key]


def assert_same(ours, values: list, what: str) -> None:
    """Bit for bit with this machine's recording; else within SPREAD x the recordings' spread."""
    ours = np.asarray(ours, dtype=float)
    if SAME_MACHINE:
        mine = np.asarray(values[0], dtype=float)
        assert ours.shape == mine.shape and np.array_equal(ours, mine), f"{what}: differs from the recording"
        return
    arrays = [np.asarray(v, dtype=float) for v in values]
    ref = arrays[0]
    spread = np.max([np.abs(a - ref) for a in arrays], axis=0)
    tol = SPREAD * spread + 1e-9 * (1.0 + np.abs(ref))
    assert ours.shape == ref.shape and np.all(np.abs(ours - ref) <= tol), \
        f"{what}: {ours} against {ref} (tolerance {tol}: no recording of this machine's libm)"


def compare_summaries(ours: dict, recorded: list[dict], what: str) -> None:
    for key, value in recorded[0].items():
        values = [r[key] for r in recorded]
        if isinstance(value, dict):
            compare_summaries(ours[key], values, f"{what}.{key}")
        elif isinstance(value, float | int) and not isinstance(value, bool) and not SAME_MACHINE:
            assert_same(ours[key], values, f"{what}.{key}")   # counts too: steps differ with the bits
        elif isinstance(value, float) or (isinstance(value, list) and value and isinstance(value[0], float)):
            assert_same(ours[key], values, f"{what}.{key}")
        else:
            assert ours[key] == value, f"{what}.{key}: {ours[key]!r} != {value!r}"


def check_sim_case(kind: str, case: dict) -> None:
    cases = [case, *[c for c in recorded(kind, case) if c is not case]] if SAME_MACHINE else recorded(kind, case)
    overrides = OLD_INTEGRATION + RESTORE.get(case["scenario"], []) + case["overrides"]
    ours = rec.sim_case(case["scenario"], overrides, case["duration"])
    what = f"{case['scenario']} {case['overrides']}"
    compare_summaries(ours["summary"], [c["summary"] for c in cases], what)
    assert_same(ours["final_state"], [c["final_state"] for c in cases], f"{what}: final state")
    if SAME_MACHINE:
        assert ours["digests"] == case["digests"], f"{what}: recorded errors or trajectories differ"


@pytest.mark.parametrize("case", DATA["fast"], ids=lambda c: f"{c['scenario']}{c['overrides']}")
def test_short_runs_are_bit_for_bit(case):
    check_sim_case("fast", case)


#: the whole run of paper-circumnavigation with the paper's heading law (80 s of one core) checks
#: the same arithmetic as its 2 s run above and the default law's whole run: scripts/soak.sh runs it
#: (DGVF_GOLDEN_ALL=1), the test suite does not
SOAK_ONLY = [("paper-circumnavigation", ["robot.heading_law=proportional"])]
FULL = [c for c in DATA["full"]
        if os.environ.get("DGVF_GOLDEN_ALL") or (c["scenario"], c["overrides"]) not in SOAK_ONLY]


@pytest.mark.parametrize("case", FULL, ids=lambda c: f"{c['scenario']}{c['overrides']}")
def test_whole_runs_are_bit_for_bit(case):
    check_sim_case("full", case)


def test_scalar_building_blocks_are_bit_for_bit():
    """Field, rates, the split and Dormand-Prince steps and the robot process's fused step."""
    ours = rec.scalar_cases()
    assert len(ours) == len(DATA["scalar"])

    def flat(v):
        return np.concatenate([np.ravel(np.asarray(x, dtype=float)) for x in (v if isinstance(v, list) else [v])])

    others = [d for d in RECORDINGS if d is not DATA]
    for j, (a, b) in enumerate(zip(ours, DATA["scalar"], strict=True)):
        assert a.keys() == b.keys()
        for key in b:
            assert_same(flat(a[key]), [flat(b[key]), *(flat(d["scalar"][j][key]) for d in others)],
                        f"scalar case {j}: {key}")


def test_without_a_recording_of_its_own_a_machine_still_finds_a_real_change(monkeypatch):
    """The tolerance a machine without its recording uses: the recorded machines' spread. Where
    they agree to the last bits, a change in the sixth digit fails it; where they do not, it is
    as loose as they are, and no looser."""
    import test_golden_m2 as me

    monkeypatch.setattr(me, "SAME_MACHINE", False)
    case = next(c for c in DATA["fast"] if c["scenario"] == "paper-experiment-circle" and not c["overrides"])
    values = [c["final_state"] for c in recorded("fast", case)]
    assert len(values) == len(RECORDINGS) >= 2
    me.assert_same(values[0], values, "the recording itself")
    with pytest.raises(AssertionError):
        me.assert_same(np.asarray(values[0]) * (1 + 1e-6), values, "a change in the sixth digit")
    wild = next(c for c in DATA["fast"] if c["scenario"] == "paper-circumnavigation" and not c["overrides"])
    values = [np.asarray(c["final_state"]) for c in recorded("fast", wild)]
    spread = np.max([np.abs(v - values[0]) for v in values], axis=0)
    me.assert_same(values[0] + 5 * spread, values, "within the spread")
    with pytest.raises(AssertionError):
        me.assert_same(values[0] + 20 * spread + 1e-3, values, "beyond it")
