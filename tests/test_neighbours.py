"""The neighbour table: newest sample wins, values predicted to the present, silent ones dropped."""

import pytest

from dgvf.agent.neighbours import Link, NeighbourTable
from dgvf.core.limits import Limits
from dgvf.runtime.admission import CoordAdmission
from dgvf.runtime.protocol import Coord

LIMITS = Limits(clock_skew=0.25, w_deviation=(1e3, 1e3), w_rate=(50.0, 50.0),
                workspace=((-10.0, -10.0), (10.0, 10.0)), target_speed=1.0, orbit_reach=1.0)


def msg(seq, t, w1, w2=0.0, sender=1, inc=7):
    return Coord(2, sender, inc, seq, t, 1000.0 + t, [w1, w2])


def table(predict=True):
    ref = (0.5, 1.0)
    link = Link(1, ref, CoordAdmission(LIMITS, (3.0, 2.0), ref, lead=0.1, period=0.04), None, loss_gap_limit=10)
    return NeighbourTable([link], (3.0, 2.0), timeout=0.5, predict=predict, period=0.04), link


def test_prediction_and_hold():
    t, link = table()
    link.arrive(msg(10, 1.0, 7.0, 4.0), now=1001.01, t_sim=1.0)
    t.release(1001.02, 1.1)
    assert t.values_at(1.1) == [[(pytest.approx(7.3), 0.5)], [(pytest.approx(4.2), 1.0)]]
    assert t.sums_at(1.1) == (1, (pytest.approx(6.8), pytest.approx(3.2)))
    held, link = table(predict=False)
    link.arrive(msg(10, 1.0, 7.0, 4.0), now=1001.01, t_sim=1.0)
    held.release(1001.02, 1.1)
    assert held.values_at(1.1) == [[(7.0, 0.5)], [(4.0, 1.0)]]


def test_losses_are_gaps_in_one_incarnations_sequence():
    _t, link = table()
    link.arrive(msg(12, 1.2, 9.0), now=1001.2, t_sim=1.2)
    link.arrive(msg(15, 1.5, 9.9), now=1001.5, t_sim=1.5)
    assert link.lost == 2  # 13 and 14 never arrived
    link.arrive(msg(200, 20.0, 9.9 + 3 * 18.5), now=1020.0, t_sim=20.0)
    assert link.lost == 2  # a long silence is an outage, not a loss
    link.arrive(msg(0, 20.1, 9.9 + 3 * 18.6, inc=8), now=1020.1, t_sim=20.1)
    assert link.lost == 2 and link.received == 4  # a restart starts its own sequence


def test_a_replayed_or_older_message_never_replaces_a_newer_one():
    t, link = table()
    link.arrive(msg(12, 1.2, 9.0), now=1001.2, t_sim=1.2)
    assert link.arrive(msg(10, 1.0, 8.4), now=1001.2, t_sim=1.2) == "replayed"
    assert link.arrive(msg(12, 1.2, 9.0), now=1001.2, t_sim=1.2) == "replayed"
    t.release(1001.2, 1.2)
    assert link.value.seq == 12 and link.rejected == 2 and link.reasons == {"replayed": 2}


def test_a_silent_neighbour_leaves_the_sum():
    t, link = table()
    link.arrive(msg(1, 1.0, 7.0), now=1001.0, t_sim=1.0)
    t.release(1001.0, 1.2)
    assert t.active == 1
    t.release(1002.0, 1.6)
    assert t.active == 0 and t.values_at(1.6) == [[], []]
