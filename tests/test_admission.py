"""What a receiver believes: no message can stop or steer a robot, and no real sender is locked out."""

import math

import pytest

from dgvf.core.limits import Limits, derive
from dgvf.core.scenario import builtin_names, load
from dgvf.runtime.admission import CoordAdmission, PoseAdmission
from dgvf.runtime.protocol import Coord, Pose

LIMITS = Limits(clock_skew=0.25, w_deviation=(100.0, 100.0), w_rate=(20.0, 20.0),
                workspace=((-2.0, -2.0), (2.0, 2.0)), target_speed=0.5, orbit_reach=0.3)
SPEEDS, REF = (0.0, 0.5), (0.0, 1.0)
WALL = 1e9  # the receiver's wall clock at t_sim = 0


def coord(seq, t, w2, inc=1, w1=0.0, t_wall=None):
    return Coord(2, 4, inc, seq, t, WALL + t if t_wall is None else t_wall, [w1, w2])


def nominal(t):
    return REF[1] + SPEEDS[1] * t


@pytest.fixture
def adm():
    return CoordAdmission(LIMITS, SPEEDS, REF, lead=0.1, period=0.04)


def feed(adm, msg, t_now):
    reason = adm.check(msg, t_now, WALL + t_now)
    if reason is None:
        adm.admit(msg)
    return reason


def test_a_real_sender_on_its_trajectory_is_believed(adm):
    for k in range(100):
        t = 0.04 * k
        assert feed(adm, coord(k, t, nominal(t) + 0.3 * math.sin(t)), t + 0.005) is None


@pytest.mark.parametrize("w2", [1e308, -1e308, 1e6, 101.0 + 1.0])
def test_absurd_but_finite_values_are_out_of_range(adm, w2):
    assert feed(adm, coord(0, 1.0, w2), 1.0) == "out of range"


def test_a_message_from_the_future_is_refused_and_never_locks_the_link(adm):
    assert feed(adm, coord(0, 1.0, nominal(1.0)), 1.0) is None
    assert feed(adm, coord(1, 1e6, nominal(1e6)), 1.04) == "from the future"
    assert feed(adm, coord(1, 1.04, nominal(1.04), t_wall=WALL + 1e6), 1.04) == "from the future"
    assert feed(adm, coord(1, 1.04, nominal(1.04)), 1.04) is None  # the real next message goes through


def test_a_jump_no_robot_can_make_is_refused_until_time_makes_it_possible(adm):
    assert feed(adm, coord(0, 1.0, nominal(1.0)), 1.0) is None
    assert feed(adm, coord(1, 1.04, nominal(1.04) + 1.0), 1.04) == "unreachable"  # 25/s > 20/s
    # after a partition of 10 s the sender may be anywhere it could reach: believed again
    assert feed(adm, coord(2, 11.0, nominal(11.0) + 50.0), 11.0) is None


def test_a_restarted_sender_is_believed_once_its_old_incarnation_is_silent_and_counted():
    adm = CoordAdmission(LIMITS, SPEEDS, REF, lead=0.1, period=0.04, silence=0.5)
    assert feed(adm, coord(500, 20.0, nominal(20.0)), 20.0) is None
    # killed at 20 s, started again 3 s later: it starts its sequence again, wherever it resumed
    # (its state file, or its scenario start) as long as it could have got there (20/s x 3 s)
    assert feed(adm, coord(0, 23.0, nominal(23.0) + 30.0, inc=99), 23.0) is None
    assert feed(adm, coord(1, 23.04, nominal(23.04) + 30.0, inc=99), 23.04) is None
    assert adm.incarnations == 1
    # killed again and back 1 s later, but somewhere it could not have reached in 1 s
    assert feed(adm, coord(0, 24.04, nominal(24.04) + 60.0, inc=7), 24.04) == "unreachable"


def test_fresh_incarnations_on_a_live_senders_key_are_refused():
    """Identity churn: a publisher that starts a new incarnation with every message was checked
    only for range and time, so in-range lies (w2 + 1) moved the fleet off its path. While the
    real sender speaks, no new incarnation is believed, however plausible its values."""
    adm = CoordAdmission(LIMITS, SPEEDS, REF, lead=0.1, period=0.04, silence=0.5)
    for k in range(200):
        t = 0.04 * k
        assert feed(adm, coord(k, t, nominal(t)), t) is None                          # the real robot
        assert feed(adm, coord(0, t + 0.01, nominal(t) + 1.0, inc=1000 + k), t + 0.01) == \
            "incarnation still speaking"                                               # the churner
    assert adm.incarnations == 0 and adm.current == 1


def test_replays_of_an_incarnation_are_refused(adm):
    for k in range(5):
        feed(adm, coord(k, 0.04 * k, nominal(0.04 * k)), 0.04 * k)
    assert feed(adm, coord(2, 0.08, nominal(0.08)), 0.2) == "replayed"
    assert feed(adm, coord(9, 0.02, nominal(0.02)), 0.2) == "replayed"  # newer number, older time


def test_target_positions_outside_the_workspace_faster_than_it_moves_or_from_the_future():
    adm = PoseAdmission(LIMITS, speed=0.5, noise_std=0.002, lead=0.1, period=0.005)

    def pose(seq, t, p, inc=3):
        return Pose(2, inc, seq, t, WALL + t, list(p))

    def feed_pose(msg, t_now):
        reason = adm.check(msg, t_now, WALL + t_now)
        if reason is None:
            adm.admit(msg)
        return reason

    assert feed_pose(pose(0, 1.0, (0.1, 0.2)), 1.0) is None
    assert feed_pose(pose(1, 1.005, (1e308, 1e308)), 1.0) == "out of range"
    assert feed_pose(pose(1, 1e6, (0.1, 0.2)), 1.0) == "from the future"
    assert feed_pose(pose(1, 1.01, (0.6, 0.2)), 1.01) == "unreachable"  # 50 m/s
    assert feed_pose(pose(1, 1.01, (0.104, 0.2)), 1.01) is None  # noise and 0.4 m/s
    assert feed_pose(pose(0, 5.0, (1.0, 1.0), inc=4), 5.0) is None  # the target restarted


@pytest.mark.parametrize("name", builtin_names())
def test_derived_limits_hold_the_whole_run_of_every_built_in_scenario(name):
    """The bounds must never bind in a run the scenario describes: checked on `dgvf sim`'s
    trajectory (positions, and every coordinate's deviation and rate)."""
    import numpy as np
    from simcache import simulated

    s = load(name)
    lim = derive(s)
    result = simulated(name)
    P = result.positions
    lo, hi = (np.array(c) for c in lim.workspace)
    reach = lim.orbit_reach + 1.0
    assert (lo - reach <= P).all() and (hi + reach >= P).all()
    for m in range(2):  # |w' - w*'| of every robot at every sample, and w at the end
        assert result.speed_error[:, m, :].max() <= lim.w_rate[m]
        w = result.final_state[s.n + 1 + m]
        speed = (s.spec.speeds.w1, s.spec.speeds.w2)[m]
        ref = np.array((s.w1_ref, s.w2_ref)[m])
        assert np.abs(w - speed * result.times[-1] - ref).max() <= lim.w_deviation[m]


def test_one_forged_sequence_number_cannot_lock_the_real_sender_out(adm):
    assert feed(adm, coord(0, 1.0, nominal(1.0)), 1.0) is None
    assert feed(adm, coord(2**40, 1.0, nominal(1.0)), 1.0) == "unreachable"  # one message per period
    assert feed(adm, coord(1, 1.04, nominal(1.04)), 1.04) is None


def test_a_send_time_long_past_is_refused(adm):
    assert feed(adm, coord(0, 1.0, nominal(1.0), t_wall=-1e308), 1.0) == "too old"
    assert feed(adm, coord(0, 1.0, nominal(1.0), t_wall=WALL - 3600.0), 1.0) == "too old"
