"""The monitor's samples: when one is complete, and when silence closes it."""

from __future__ import annotations

from dgvf.agent.main import Agent
from dgvf.core.scenario.build import load
from dgvf.monitor.observer import Observer

WALL0 = 1.7e9


def test_a_sample_waits_for_a_staggered_robot_that_reports_late_in_a_slow_period():
    """At 0.5 Hz the last of five staggered robots stamps tick k 1.6 s after the grid, later than
    the 1 s of silence that otherwise closes a sample: the sample must wait for it."""
    s = load("paper-experiment-circle", ["network.rate_hz=0.5", "network.telemetry_hz=0.5", "network.stagger=true"])
    T, n = 1.0 / s.spec.network.rate_hz, s.count
    agents = [Agent(s, i, 1.0) for i in range(n)]
    obs = Observer(s)
    k, t = 1, 2.0
    obs.start_clock(t)                            # samples from tick k on
    for i, agent in enumerate(agents):
        agent.start(WALL0, 0)
        agent.estimator.update(t, tuple(s.target_motion.position(t)))
        now = t + i / n * T                     # the simulated time robot i reports tick k
        obs.start_clock(now)
        obs.add_state(agent.state_payload(k, t), f"dgvf/{s.name}/agent/{i}/state")
        ready = obs.ready(t_now=now)
        if i < n - 1:
            assert ready == [], (i, now)          # still waiting for robots n - 1, ...
    assert len(ready) == 1 and ready[0].complete and sorted(ready[0].states) == list(range(n))
