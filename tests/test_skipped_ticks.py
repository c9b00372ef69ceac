"""An agent that wakes up whole periods late skips those ticks, but still reports the last
telemetry tick among them: the monitor's sample at a tick waits for every robot, and at the end of
a run that sample decides whether the run completed."""

from __future__ import annotations

import pytest

from dgvf.agent.main import Agent
from dgvf.core.scenario import load
from dgvf.runtime import protocol as P

WALL0 = 1.7e9


def started() -> Agent:
    a = Agent(load("paper-formation"), 0, 1.0)
    a.start(WALL0, 0)
    return a


def reports(a: Agent, k: int) -> list[P.State]:
    t = k * a.period
    out = a.tick(k, t, WALL0 + t)
    v = P.Validator()
    return [v.state(p, 0, a.n, a.m) for p in (out.skipped_state, out.state) if p is not None]


# paper-formation: 25 Hz, telemetry at 5 Hz, so ticks 0, 5, 10, ... report
@pytest.mark.parametrize(("first", "last", "reported"), [
    (1, 4, [0, 5]),       # no telemetry tick skipped: tick 5 reports as usual
    (3, 7, [0, 5]),       # tick 5 skipped: reported at tick 8
    (6, 9, [0, 5, 10]),   # woken on a telemetry tick
    (3, 12, [0, 10]),     # two skipped: the last one is reported
])
def test_the_last_telemetry_tick_skipped_over_is_reported_with_its_own_time_and_state(first, last, reported):
    steady, late = started(), started()
    assert steady.telemetry_every == 5
    expected = {}
    for k in range(last + 2):
        for st in reports(steady, k):
            expected[st.tick] = st
    got = []
    for k in range(last + 2):
        if first <= k <= last:
            continue
        got += reports(late, k)
    assert [st.tick for st in got] == reported
    for st in got:
        ref = expected[st.tick]
        assert st.t_sim == ref.t_sim
        # the same motion in longer steps: robot processes control the error relative to |phi|,
        # so far from the path the two differ by parts in 1e4 (a tick's motion is 100 times that)
        assert st.x == pytest.approx(ref.x, rel=2e-3)
        assert st.w == pytest.approx(ref.w, rel=2e-3)
    # and the agent goes on from the tick it woke at, at the state it would have had
    assert late.loop.y == pytest.approx(steady.loop.y, rel=2e-3)
    assert late.t_state == steady.t_state
