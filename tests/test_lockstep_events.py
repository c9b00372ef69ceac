"""Event-triggered coordination (network.trigger = event) on every paper scenario, in lock step
(dgvf.runtime.lockstep: the real agent, target and monitor loops on one virtual clock): each
converges, also under 20 % loss and 100 ms delay, with far fewer messages and every agent at
least at every heartbeat. Lock step counts the rule's messages, not the machine's: no tick is
late or skipped. tests/test_runtime.py runs an event-triggered fleet of real processes.

Short runs (the transient is where events are sent, so a short run shows less saving than the
60 s runs of bench/event_trigger.py); the counters are the agents' own."""

from __future__ import annotations

import math

import pytest

from dgvf.core.scenario import load
from dgvf.runtime.lockstep import Lockstep

EVENT = ["network.trigger=event"]


def run(name: str, duration: float, extra: list[str] = ()) -> tuple[dict, Lockstep]:
    overrides = [*EVENT, *extra, f"duration={duration}"]
    fleet = Lockstep(name, overrides)
    return fleet.run(), fleet


def assert_event_run(name: str, summary: dict, fleet: Lockstep, most: float) -> None:
    """Converged within the scenario's tolerances; the fleet sent on at most ``most`` of its ticks
    (an agent on 1.5 x that), every agent at least every heartbeat."""
    assert summary["status"] == "completed", summary["events"][-5:]
    assert summary["converged_at"] is not None, summary["final"]
    tol, final = summary["tolerances"], summary["final"]
    assert final["path_error_max"] <= tol["path"] and max(final["coord_error_max"]) <= tol["coord"], final
    s = fleet.s
    ev, T = s.spec.network.event, 1.0 / s.spec.network.rate_hz
    heartbeat_ticks = math.floor(ev.heartbeat / T + 1e-9)
    for a in fleet.agents:
        assert a.late == a.skipped == 0
        assert a.sent <= 1.5 * most * a.ticks, (a.i, a.sent, a.ticks)
        assert a.sent >= a.ticks / heartbeat_ticks - 2, (a.i, a.sent, a.ticks)  # the heartbeat holds
    sent, ticks = sum(a.sent for a in fleet.agents), sum(a.ticks for a in fleet.agents)
    assert sent < most * ticks, (sent, ticks)
    assert summary["messages"]["rejected"] == 0


# (scenario, simulated s, the largest share of ticks the fleet may send on)
RUNS = [
    ("paper-experiment-circle", 20, 0.25),
    ("paper-experiment-star", 20, 0.25),
    ("paper-enclosing", 40, 0.3),
    ("paper-circumnavigation", 12, 0.4),   # converged at 10.6 s (lock step is the same every run)
    ("paper-formation", 40, 0.4),   # converges at ~27 s; most events come before (17 % over 60 s)
]


@pytest.mark.parametrize("name, duration, most", RUNS, ids=[r[0] for r in RUNS])
def test_every_paper_scenario_converges_on_events(name, duration, most):
    summary, fleet = run(name, duration)
    assert_event_run(name, summary, fleet, most)


def test_event_mode_converges_under_loss_and_delay():
    name = "paper-experiment-circle"
    summary, fleet = run(name, 20, ["faults.delay={time_ms=100, jitter_ms=20}", "faults.loss={percent=20}"])
    assert_event_run(name, summary, fleet, 0.25)
    m = summary["messages"]
    # ~600 messages arrive (periodic: ~9000), so 20 % loss reads 20 +- 5 % at three sigma
    assert 0.12 < m["dropped_by_faults"] / m["received"] < 0.28
    # information age: how long a receiver has predicted a neighbour without news; with a
    # heartbeat of 0.35 s, 100 +- 20 ms of delay and lost heartbeats it stays under the timeout
    assert 100.0 <= m["information_age_ms"]["p50"] <= 400.0
    assert m["information_age_ms"]["p99"] <= 1000 * load(name).spec.network.neighbour_timeout + 40
