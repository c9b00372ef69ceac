"""Event-triggered coordination (network.trigger = event) with real processes and a real router:
every paper scenario converges, also under 20 % loss and 100 ms delay, with far fewer messages.

Short runs (the transient is where events are sent, so a short run shows less saving than the
60 s runs of bench/event_trigger.py); the counters are the agents' own, from the summary."""

from __future__ import annotations

import math

import pytest
from runtime_helpers import dgvf_run, processes_with, run_env

from dgvf.core.scenario.build import load

pytestmark = pytest.mark.slow

EVENT = ["--set", "network.trigger=event"]


def assert_event_run(name, proc, summary, env, most: float) -> None:
    """Converged within the scenario's tolerances; the fleet sent on at most ``most`` of its ticks
    (an agent on 1.5 x that), every agent at least every heartbeat; nothing left running."""
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert summary["status"] == "completed" and summary["processes"]["died"] == []
    assert summary["converged_at"] is not None, (summary["final"], summary["messages"]["agents"])
    tol, final = summary["tolerances"], summary["final"]
    coord = [c for c in final["coord_error_max"] if c is not None]  # None: a coordinate nobody reported
    assert coord and final["path_error_max"] <= tol["path"] and max(coord) <= tol["coord"], final
    s = load(name, ["network.trigger=event"])
    ev, T = s.spec.network.event, 1.0 / s.spec.network.rate_hz
    heartbeat_ticks = math.floor(ev.heartbeat / T + 1e-9)
    agents = summary["messages"]["agents"]
    assert sorted(agents, key=int) == [str(i) for i in range(s.count)]
    for i, a in agents.items():
        assert a["sent"] <= 1.5 * most * a["ticks"], (i, a)
        assert a["sent"] >= a["ticks"] / heartbeat_ticks - 2, (i, a)  # the heartbeat holds
    total = sum(a["ticks"] for a in agents.values())
    assert summary["messages"]["sent"] == sum(a["sent"] for a in agents.values()) < most * total
    assert summary["messages"]["rejected"] == 0
    assert processes_with(env) == []


# (scenario, simulated s, time scale, the largest share of ticks the fleet may send on).
# paper-circumnavigation's 27 unicycles at 50 Hz need ~5 ms of CPU per tick each (max_step 4 ms
# on stiff orbits): about 7 cores at time scale 1, so it runs at 0.1 on a 2-core machine (0.2
# skipped most ticks while other tests shared the machine).
RUNS = [
    ("paper-experiment-circle", 20, 1.0, 0.25),
    ("paper-experiment-star", 20, 1.0, 0.25),
    ("paper-enclosing", 40, 2.0, 0.3),
    ("paper-circumnavigation", 16, 0.1, 0.4),
    # converges at ~27 s; most events come before (17 % over 60 s). At time scale 1, 82 agents, the
    # router and the recording monitor overload this machine (docs/performance.md): half speed
    ("paper-formation", 40, 0.5, 0.4),
]


@pytest.mark.parametrize("name, duration, scale, most", RUNS, ids=[r[0] for r in RUNS])
def test_every_paper_scenario_converges_on_events(tmp_path, name, duration, scale, most):
    env = run_env()
    proc, summary = dgvf_run([name, "--duration", str(duration), "--time-scale", str(scale), *EVENT],
                             tmp_path, env, timeout=duration / scale + 300)
    assert_event_run(name, proc, summary, env, most)


def test_event_mode_converges_under_loss_and_delay(tmp_path):
    env = run_env()
    name = "paper-experiment-circle"
    proc, summary = dgvf_run([name, "--duration", "20", "--delay-ms", "100", "--jitter-ms", "20",
                              "--loss-pct", "20", *EVENT], tmp_path, env, timeout=320)
    assert_event_run(name, proc, summary, env, 0.25)
    m = summary["messages"]
    # ~600 messages arrive (periodic: ~9000), so 20 % loss reads 20 +- 5 % at three sigma
    assert 0.12 < m["dropped_by_faults"] / m["received"] < 0.28
    # information age: how long a receiver has predicted a neighbour without news; with a
    # heartbeat of 0.35 s, 100 +- 20 ms of delay and lost heartbeats it stays under the timeout
    assert 100.0 <= m["information_age_ms"]["p50"] <= 400.0
    assert m["information_age_ms"]["p99"] <= 1000 * load(name).spec.network.neighbour_timeout + 40
