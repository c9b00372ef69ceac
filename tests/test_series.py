"""One record of a run's errors (monitor/series.py): the monitor's own view, and the same read back
from its Rerun recording, judged by one rule: every behaviour's errors and the leader's, and only
a complete sample can be within tolerance."""

from __future__ import annotations

import math

import pytest

from dgvf.monitor.recording import Recording
from dgvf.monitor.series import Series, read
from dgvf.runtime.lockstep import Lockstep


def test_back_within_tolerance_is_the_first_complete_sample_after_the_heal_that_stays_within():
    nan = math.nan
    s = Series(2)
    path = [[0.001, 0.001], [0.001, 0.001], [0.5, nan], [0.5, 0.3], [0.002, 0.001], [0.1, 0.001],
            [0.001, nan], [0.001, 0.002], [nan, 0.001], [0.001, 0.001]]
    for k, p in enumerate(path):
        s.add(float(k), p, [[0.001]], nan, sum(not math.isnan(v) for v in p))
    assert s.back_within(3.0, [9.0], 5e-3, 1e-2) == 7.0  # 4 is within but 5 is not; 6 is incomplete
    assert s.back_within(3.0, [5.0], 5e-3, 1e-2) == 4.0  # held until the next fault: 5 is its doing
    assert s.back_within(0.0, [1.0], 5e-3, 1e-2) == 0.0
    assert s.back_within(3.0, [9.0], 5e-3, 1e-2, until=6.0) is None  # a formation replaced at 6
    s.coord[8] = [[0.02]]  # a reported coordination error out of tolerance resets it
    assert s.back_within(3.0, [], 5e-3, 1e-2) == 9.0
    assert s.peak(2.0, 3.0) == (0.5, 0.001)
    assert s.converged_at(5e-3, 1e-2) == 9.0


def test_a_faults_recovery_is_found_whatever_the_other_faults_do():
    """Overlapping, nested and back-to-back faults: each one's recovery is the first time after
    its own heal from which the fleet stays within tolerance until a fault that starts later."""
    s = Series(1)
    bad = {11, 12, 13, 14, 15, 16, 17, 21, 22}  # disturbed 11-17 and 21-22 (a fault at 21)
    for k in range(30):
        s.add(float(k), [0.5 if k in bad else 0.001], [[0.001]], math.nan, 1)
    tol = 5e-3, 1e-2
    # a router restart 10-14 overlapped by a partition 11-17: back at 18 for both
    assert s.back_within(14.0, [10.0, 11.0, 21.0], *tol) == 18.0
    assert s.back_within(17.0, [10.0, 11.0, 21.0], *tol) == 18.0
    # a kill 12-13 nested in a partition 11-17: the kill's recovery waits for the partition's heal
    assert s.back_within(13.0, [11.0, 12.0, 21.0], *tol) == 18.0
    # back to back: a kill 10-15 and a pause 15-17
    assert s.back_within(15.0, [10.0, 15.0, 21.0], *tol) == 18.0
    # the fault at 21 starts after the fleet was back and does not undo it; a disturbance that
    # no fault explains does
    assert s.back_within(17.0, [11.0], *tol) == 23.0


def test_every_behaviour_and_the_leader_count():
    s = Series(1)
    s.add(0.0, [0.001], [[0.0], [0.0], [0.5]], math.nan, 1)   # w3 out of tolerance
    s.add(1.0, [0.001], [[0.0], [0.0], [0.0]], 0.5, 1)        # the leader's edge out of tolerance
    s.add(2.0, [0.001], [[0.0], [0.0], [0.0]], 0.0, 1)
    assert [s.exceeds(k, 5e-3, 1e-2) for k in range(3)] == [True, True, False]
    assert s.converged_at(5e-3, 1e-2) == 2.0


def rounded(v: float | None, digits: int) -> float | None:
    return None if v is None else round(v, digits)


# the path fast (k = 5), and the wave's consensus or the leader's edge slow, so that they are the
# last errors to settle after robot 1 is paused for a second
@pytest.mark.parametrize("name, overrides, duration", [
    ("enclosing-wave", ["gains.k=5", "behaviours[0].kc=0.2"], 20),   # m = 3
    ("paper-enclosing", ["gains.k=5", "target.leader={robots=[0], kc=0.2}"], 30),   # pinned
])
def test_the_recording_read_back_judges_a_run_as_the_monitor_did(tmp_path, name, overrides, duration):
    """A run in lock step with a fault, recorded as the monitor records: the series read from the
    file is the monitor's, to the last bit, and gives the summary's converged_at and recovery. A
    reader that looks at w1 and w2 only (as two did: `dgvf up` then scored recoveries differently
    from `dgvf run`) gets another answer on these scenarios, which this checks too."""
    from dgvf.core.scenario import load

    pause = "faults.schedule=[{kind='pause', at=6.0, duration=1.0, robots=[1]}]"
    options = [*overrides, f"duration={duration}", pause]
    s = load(name, options)
    rec = Recording(s, str(tmp_path / "run.rrd"))
    fleet = Lockstep(name, options, recording=rec)
    summary = fleet.run()
    rec.close()
    ours, theirs = read(tmp_path / "run.rrd"), fleet.monitor.obs.series
    assert ours.t == pytest.approx(theirs.t, abs=1e-9)   # (the recording keeps times in nanoseconds)
    assert ours.reported == theirs.reported and ours.robots == s.count
    for a, b in ((ours.path, theirs.path), (ours.coord, theirs.coord), ([ours.leader], [theirs.leader])):
        assert str(a) == str(b)     # NaN where a report was missing, in the same places
    tol = summary["tolerances"]
    assert rounded(ours.converged_at(tol["path"], tol["coord"]), 6) == summary["converged_at"]
    [fault] = summary["faults"]
    back = ours.back_within(fault["healed_at"], [], tol["path"], tol["coord"])
    assert rounded(back, 3) == fault["back_within_tolerance_at"]
    # w1 and w2 alone (as two readers had it) call the fleet back sooner, or back at all
    two = Series(ours.robots, ours.t, ours.path, [c[:2] for c in ours.coord],
                 [math.nan] * len(ours), ours.reported)
    early = two.back_within(fault["healed_at"], [], tol["path"], tol["coord"])
    assert early is not None and (back is None or early < back), (early, back)
