"""The neighbour table: newest sample wins, values predicted to the present, silent ones dropped."""

import pytest

from dgvf.agent.neighbours import Link, NeighbourTable
from dgvf.runtime.protocol import Coord


def msg(seq, t, w1, w2=0.0, sender=1):
    return Coord(1, sender, seq, t, 1000.0 + t, w1, w2)


def table(predict=True):
    link = Link(1, (0.5, 1.0), None, loss_gap_limit=10)
    return NeighbourTable([link], (3.0, 2.0), timeout=0.5, predict=predict, period=0.04), link


def test_prediction_and_hold():
    t, link = table()
    link.arrive(msg(10, 1.0, 7.0, 4.0), now=1000.01)
    t.release(1000.02, 1.1)
    assert t.values_at(1.1) == ([(pytest.approx(7.3), 0.5)], [(pytest.approx(4.2), 1.0)])
    held, link = table(predict=False)
    link.arrive(msg(10, 1.0, 7.0, 4.0), now=1000.01)
    held.release(1000.02, 1.1)
    assert held.values_at(1.1) == ([(7.0, 0.5)], [(4.0, 1.0)])


def test_older_samples_never_replace_newer_ones_and_losses_are_counted():
    t, link = table()
    link.arrive(msg(12, 1.2, 9.0), now=1.0)
    link.arrive(msg(10, 1.0, 7.0), now=1.0)  # reordered
    t.release(1.0, 1.2)
    assert link.value.seq == 12 and link.stale == 1
    link.arrive(msg(15, 1.5, 9.0), now=2.0)
    assert link.lost == 2  # 13 and 14 never arrived
    link.arrive(msg(200, 20.0, 9.0), now=3.0)
    assert link.lost == 2  # a long silence is an outage, not a loss


def test_a_silent_neighbour_leaves_the_sum():
    t, link = table()
    link.arrive(msg(1, 1.0, 7.0), now=1.0)
    t.release(1.0, 1.2)
    assert t.active == 1
    t.release(2.0, 1.6)
    assert t.active == 0 and t.values_at(1.6) == ([], [])
