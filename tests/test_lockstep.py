"""The lock-step driver (dgvf.runtime.lockstep): its bus delivers as Zenoh does for the calls the
loops make, and a fleet on it runs the real loops to the same result every time."""

from __future__ import annotations

import pytest

from dgvf.runtime.clock import Grid, VirtualClock
from dgvf.runtime.lockstep import Bus, Lockstep, matches


@pytest.mark.parametrize(("expr", "key", "hit"), [
    ("a/b/c", "a/b/c", True), ("a/*/c", "a/b/c", True), ("a/*", "a/b/c", False), ("a/**", "a/b/c", True),
    ("a/**/c", "a/c", True), ("a/**/c", "a/x/y/c", True), ("a/**/c", "a/x/y/d", False), ("*/b", "a/b", True),
    ("dgvf/s/alive/**", "dgvf/s/alive/agent/3", True), ("dgvf/s/agent/*/state", "dgvf/s/agent/3/coord", False),
])
def test_key_expressions_match_as_zenohs_do(expr, key, hit):
    assert matches(expr, key) is hit


def test_a_ring_keeps_the_newest_delivered_samples_and_nothing_before_its_time():
    clock = VirtualClock(100.0)
    bus = Bus(clock, latency=0.01)
    net = bus.transport()
    ring = net.ring("k/*", 3)
    other = net.ring("k/b", 8)
    pub = net.publisher("k/a")
    for j in range(5):
        pub.put(bytes([j]))
    assert ring.payloads() == []                       # not yet delivered: 10 ms of latency
    clock.set(100.02)
    assert ring.payloads() == [b"\x02", b"\x03", b"\x04"]   # the three newest; the oldest dropped
    assert ring.payloads() == [] and other.payloads() == []  # k/b heard nothing of k/a
    pub.put(b"late")
    clock.set(100.025)
    assert ring.payloads() == []
    clock.set(100.031)
    assert [s.key for s in ring.samples()] == ["k/a"]


def test_liveliness_history_tokens_and_a_router_that_goes_and_comes_back():
    clock = VirtualClock(0.0)
    bus = Bus(clock, latency=0.0)
    net = bus.transport()
    first = net.token("s/alive/agent/0")
    watch = net.liveliness("s/alive/**", 16)
    assert [(s.key, s.put) for s in watch.samples()] == [("s/alive/agent/0", True)]   # history
    second = net.token("s/alive/agent/1")
    sub, pub = net.ring("s/x", 4), net.publisher("s/x")
    bus.router(False)
    pub.put(b"lost")                                   # nothing is carried while the router is down
    first.undeclare()
    bus.router(True)
    pub.put(b"after")
    assert [(s.key, s.put) for s in watch.samples()] == [
        ("s/alive/agent/1", True), ("s/alive/agent/0", False), ("s/alive/agent/1", False),
        ("s/alive/agent/1", True)]                     # agent 0 left while the router was away
    assert sub.payloads() == [b"after"]
    second.undeclare()


def test_the_grid_skips_whole_periods_and_starts_late_processes_on_the_next_tick():
    g = Grid(10.0, 0.1, now=9.0)
    assert g.k == 0 and g.deadline() == 10.0
    assert g.arrive(10.01) == (0, pytest.approx(0.01))
    g.k += 1
    assert g.arrive(10.35)[0] == 2 and g.k == 3       # ticks 1 and 2 are skipped
    assert Grid(10.0, 0.1, now=10.25).k == 3


def test_a_fleet_in_lock_step_runs_the_same_way_every_time():
    """paper-experiment-circle for 8 s: two runs give the same summary, to the last bit, and every
    agent ran every tick on time (there is no load to make one late)."""
    one, two = (Lockstep("paper-experiment-circle", ["duration=8"]).run() for _ in range(2))
    assert one["status"] == "completed" and one["samples"]["complete"] == one["samples"]["total"] == 40
    for key in ("final", "converged_at", "messages", "samples", "safety"):
        assert one[key] == two[key], key
    ticks = one["messages"]["ticks"]
    assert ticks["late"] == ticks["skipped"] == 0 and ticks["total"] == 5 * (8 * 30 + 1)
    # every message of every neighbour: an agent first sends at tick 1 (at tick 0 it has no target
    # position yet), and the statistics at tick 240 count what arrived by then, from ticks 1..239
    assert one["messages"]["sent"] == 5 * 8 * 30 and one["messages"]["received"] == 5 * 2 * (8 * 30 - 1)


def test_a_run_whose_robots_hold_their_state_is_failed_not_completed():
    """Every robot's loop guard refuses every step (w further from nominal than the limit allows
    from the start): the robots report throughout, holding, and the run is failed, saying so
    (it once ended completed while no robot moved)."""
    fleet = Lockstep("paper-experiment-circle", ["duration=3", "limits.w_deviation=1e-3"])
    summary = fleet.run()
    assert summary["status"] == "failed" and summary["agents"]["holding"] == [0, 1, 2, 3, 4]
    assert summary["agents"]["reporting"] == 5 and summary["messages"]["guard_events"] > 0
    assert any("robots 0, 1, 2, 3, 4 were holding their last good state at the end" in line
               for line in fleet.logs["monitor"])
