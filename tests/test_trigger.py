"""Event-triggered coordination without a network: the sender's rule, the agent publishing by it,
the receivers' loss counts, the scenario keys and `dgvf check`'s bound (the runs with real
processes are in tests/test_event_runtime.py)."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from dgvf.agent.main import Agent
from dgvf.agent.neighbours import Link
from dgvf.agent.trigger import EventTrigger
from dgvf.core.limits import Limits
from dgvf.core.scenario import ScenarioError, builtin_names, load
from dgvf.core.scenario.check import _trigger_gain, analyse
from dgvf.core.scenario.schema import EventTrigger as EventSpec
from dgvf.runtime import protocol as P
from dgvf.runtime.admission import CoordAdmission

WALL0 = 1.7e9
T = 0.04  # 25 Hz
SPEEDS = (3.0, 0.5)


def trigger(c0=1e-3, c1=0.0, alpha=1.0, heartbeat=0.3, predict=True) -> EventTrigger:
    return EventTrigger(EventSpec(c0=c0, c1=c1, alpha=alpha, heartbeat=heartbeat), T, predict)


def nominal(t, w0=(1.0, 2.0)):
    return tuple(w + s * t for w, s in zip(w0, SPEEDS, strict=True))


def test_on_the_nominal_motion_only_the_heartbeat_speaks_and_never_later_than_it():
    tr = trigger()
    sent = [k for k in range(200) if tr.due(k * T, nominal(k * T), SPEEDS)]
    assert sent[0] == 0 and tr.why["start"] == 1
    # 0.3 s at 25 Hz: every 7 ticks (0.28 s), the last tick that keeps the silence within 0.3 s
    assert np.diff(sent).tolist() == [7] * (len(sent) - 1) and tr.why["event"] == 0


def test_a_drift_beyond_the_threshold_publishes_at_once_and_below_it_does_not():
    tr = trigger(c0=1e-3)
    assert tr.due(0.0, nominal(0.0), SPEEDS)
    w = nominal(2 * T)
    assert not tr.due(2 * T, (w[0] + 0.9e-3, w[1] - 0.9e-3), SPEEDS)   # within the threshold
    assert tr.due(3 * T, (nominal(3 * T)[0], nominal(3 * T)[1] + 1.1e-3), SPEEDS)
    assert tr.why["event"] == 1 and tr.t_last == pytest.approx(3 * T)


def test_the_decaying_term_lets_the_transient_go_coarsely():
    tr = trigger(c0=1e-4, c1=0.1, alpha=0.5)
    assert tr.threshold(0.0) == pytest.approx(0.1001)
    assert tr.threshold(20.0) == pytest.approx(1e-4 + 0.1 * math.exp(-10))
    tr.due(0.0, nominal(0.0), SPEEDS)
    off = (nominal(T)[0] + 0.05, nominal(T)[1])
    assert not tr.due(T, off, SPEEDS)          # 0.05 off at t = 0.04: below 0.1 e^-0.02
    late = trigger(c0=1e-4, c1=0.1, alpha=0.5)
    late.due(20.0, nominal(20.0), SPEEDS)
    assert late.due(20.0 + T, (nominal(20.0 + T)[0] + 0.05, nominal(20.0 + T)[1]), SPEEDS)


def test_a_held_prediction_is_what_the_sender_compares_with():
    # with prediction = none the receivers hold w_j, so the nominal motion itself is an error
    tr = trigger(c0=1e-2, heartbeat=10.0, predict=False)
    sent = [k for k in range(20) if tr.due(k * T, nominal(k * T), SPEEDS)]
    # w1 moves 3 per second, 0.12 per tick: every tick is an event
    assert sent == list(range(20)) and tr.why["event"] == 19


def test_a_reset_publishes_at_the_next_tick():
    tr = trigger()
    tr.due(0.0, nominal(0.0), SPEEDS)
    assert not tr.due(T, nominal(T), SPEEDS)
    tr.reset()
    assert tr.due(2 * T, nominal(2 * T), SPEEDS) and tr.why == {"start": 1, "reset": 1}


def coords(payloads):
    return [msgspec.msgpack.decode(p, type=P.Coord) for p in payloads]


def test_an_agent_publishes_so_that_its_neighbours_prediction_stays_within_the_threshold():
    """A real agent (paper-formation's robot 0, alone) from its start: what its neighbours would
    predict from the messages it sent is within threshold(t) of its w at every tick."""
    s = load("paper-formation", ["network.trigger=event"])
    agent = Agent(s, 0, 1.0)
    agent.start(WALL0, 0)
    ev, n = s.spec.network.event, agent.n
    last, sent, worst = None, [], 0.0
    for k in range(500):  # 20 s
        t = k * agent.period
        w = tuple(agent.loop.y[n + 1:])
        out = agent.tick(k, t, WALL0 + t)
        if out.coord is not None:
            last = msgspec.msgpack.decode(out.coord, type=P.Coord)
            assert last.seq == len(sent) and last.t_sim == t and tuple(last.w) == w
            sent.append(k)
        predicted = [wj + sp * (t - last.t_sim) for wj, sp in zip(last.w, s.speeds, strict=True)]
        err = max(abs(a - b) for a, b in zip(w, predicted, strict=True))
        assert err <= ev.c0 + ev.c1 * math.exp(-ev.alpha * t) + 1e-12, (k, err)
        worst = max(worst, err)
        assert k - sent[-1] <= ev.heartbeat / agent.period  # never silent for longer than a heartbeat
    assert sent[0] == 0 and agent.sent == len(sent)
    assert worst > 0.5 * ev.c0           # the rule was exercised, not only the heartbeat
    assert len(sent) < 0.3 * 500         # and it is a saving: periodic sends 500


def test_a_periodic_agent_still_publishes_every_tick():
    s = load("paper-formation")
    agent = Agent(s, 0, 1.0)
    agent.start(WALL0, 0)
    assert agent.trigger is None
    seqs = [msgspec.msgpack.decode(agent.tick(k, k * agent.period, WALL0 + k * agent.period).coord,
                                   type=P.Coord).seq for k in range(50)]
    assert seqs == list(range(50)) and agent.sent == 50


def test_an_agent_publishes_when_a_reconfiguration_applies_and_when_it_becomes_ready():
    # no events and a long heartbeat: what is sent is the start and the reconfiguration only
    mine = ["network.trigger=event", "network.event.c0=10", "network.event.c1=0", "network.event.heartbeat=5",
            "network.neighbour_timeout=6"]
    s = load("paper-experiment-circle", mine)
    agent = Agent(s, 2, 1.0, loader=lambda extra: load("paper-experiment-circle", [*mine, *extra]))
    agent.start(WALL0, 0)
    sent = []
    for k in range(60):
        t = k * agent.period
        if k >= 5:  # the target is heard from tick 5: not ready before the estimator is
            agent.estimator.update(t, tuple(s.target_motion.position(t)))
        if k == 10:
            cmd = P.encode(P.Reconfigure(P.VERSION, 1, 1.0, WALL0, ["speeds.w2=0.04"]))
            agent.accept_commands([cmd], t)
        if agent.tick(k, t, WALL0 + t).coord is not None:
            sent.append(k)
    ready = sent[0]  # the first tick with an estimate of the target
    assert 5 <= ready < 30 and sent == [ready, 30], sent  # t_apply = 1.0 s is tick 30 at 30 Hz
    assert agent.trigger.why == {"start": 1, "reset": 1}  # not ready before tick 5 is still the start


LIMITS = Limits(clock_skew=0.25, w_deviation=(1e3, 1e3), w_rate=(50.0, 50.0),
                workspace=((-10.0, -10.0), (10.0, 10.0)), target_speed=1.0, orbit_reach=1.0)


def link(silence):
    ref = (0.0, 0.0)
    return Link(1, ref, CoordAdmission(LIMITS, SPEEDS, ref, lead=0.1, period=T), None, loss_gap_limit=12,
                loss_silence=silence)


def arrive(lk, seq, t):
    lk.arrive(P.Coord(P.VERSION, 1, 7, seq, t, WALL0 + t, list(nominal(t, (0.0, 0.0)))), WALL0 + t, t)


def test_event_mode_counts_missing_numbers_as_losses_only_within_a_live_senders_silence():
    lk = link(silence=0.35 + T)  # the default heartbeat, rounded up by a tick
    arrive(lk, 0, 1.0)
    arrive(lk, 2, 1.64)         # one heartbeat lost: two heartbeats of silence (over the 0.5 s timeout)
    assert lk.lost == 1
    arrive(lk, 4, 4.4)          # one number missing over 2.8 s: an outage (a partition), not a loss
    assert lk.lost == 1
    periodic = link(silence=None)  # periodic keeps counting by numbers alone
    arrive(periodic, 0, 1.0)
    arrive(periodic, 4, 4.4)
    assert periodic.lost == 3


def test_the_event_keys_are_checked_with_the_key_at_fault():
    with pytest.raises(ScenarioError, match=r"network\.neighbour_timeout: .*not longer than network\.event\.heartbeat"):
        load("paper-formation", ["network.trigger=event", "network.event.heartbeat=0.5"])
    with pytest.raises(ScenarioError, match=r"network\.event\.heartbeat: .*shorter than a tick"):
        load("paper-formation", ["network.trigger=event", "network.event.heartbeat=0.01"])
    with pytest.raises(ScenarioError, match=r"network\.event\.c0"):
        load("paper-formation", ["network.event.c0=-1"])
    with pytest.raises(ScenarioError, match=r"network\.trigger.*expected one of: event, periodic"):
        load("paper-formation", ["network.trigger=sometimes"])
    # periodic runs do not use the event keys: a short timeout stays valid there
    assert load("paper-formation", ["network.neighbour_timeout=0.2"]).spec.network.trigger == "periodic"


@pytest.mark.parametrize("name", builtin_names())
def test_every_built_in_scenario_checks_clean_with_the_event_defaults(name):
    assert analyse(load(name, ["network.trigger=event"])).warnings == []


def test_check_warns_when_the_threshold_is_too_large_for_the_tolerance():
    report = analyse(load("paper-formation", ["network.trigger=event", "network.event.c0=1e-3"]))
    assert any("too large for tolerances.coord = 0.001" in w for w in report.warnings), report.warnings
    report = analyse(load("paper-formation", ["network.trigger=event", "network.event.heartbeat=0.45"]))
    assert any("one late heartbeat drops a neighbour" in w for w in report.warnings), report.warnings


def test_the_bound_is_reached_by_the_worst_constant_errors():
    """_trigger_gain's worst case, played out: the consensus with each receiver's errors of size e
    and the worst signs settles at gain x e on one edge, and random signs stay below it."""
    s = load("paper-experiment-circle")
    L = s.graph.laplacian()
    gain, e = _trigger_gain(s), 1e-3
    ell = np.full(s.count, 1.0 / s.count)
    M = np.linalg.pinv(L) @ (np.eye(s.count) - np.outer(np.ones(s.count), ell))
    a, b = max(s.graph.edges, key=lambda ab: np.abs(M[ab[0]] - M[ab[1]]) @ np.diag(L))

    def settle(bias):  # x' = -(L x - bias), integrated to rest
        x = np.zeros(s.count)
        for _ in range(20000):
            x += 0.01 * -(L @ x - bias)
        return x

    x = settle(np.sign(M[a] - M[b]) * np.diag(L) * e)
    assert abs(x[a] - x[b]) == pytest.approx(gain * e, rel=1e-6)
    rng = np.random.default_rng(3)
    for _ in range(20):
        bias = np.array([sum(rng.choice([-e, e]) for _ in range(int(L[i, i]))) for i in range(s.count)])
        y = settle(bias)
        assert max(abs(y[i] - y[j]) for i, j in s.graph.edges) <= gain * e + 1e-12
