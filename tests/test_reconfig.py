"""Live reconfiguration without a network: the message's form, what a process admits and when it
applies it, what can change live, an agent and the monitor switching at the same tick, and the
commander refusing before it sends (the run with real processes is in tests/test_reliability.py)."""

from __future__ import annotations

import math
import subprocess
import sys

import msgspec
import pytest

from dgvf.agent.main import Agent
from dgvf.core.scenario import ScenarioError, load
from dgvf.core.scenario.live import check_live, merge
from dgvf.monitor.observer import Observer
from dgvf.runtime import protocol as P
from dgvf.runtime.command import ConfigStore
from dgvf.runtime.reconfig import Reconfigurations, first_tick

CIRCLE = "paper-experiment-circle"
UNEVEN = "groups[0].w2_offset=[0.0, 0.8, 1.6, 3.4, 4.6]"
WALL0 = 1.7e9


def reconfigure(seq=1, t_apply=1.0, overrides=(UNEVEN,)) -> bytes:
    return P.encode(P.Reconfigure(P.VERSION, seq, t_apply, WALL0, list(overrides)))


@pytest.mark.parametrize("payload, reason", [
    (b"", "malformed"),
    (b"\xff\x00garbage", "malformed"),
    (msgspec.msgpack.encode([P.VERSION, "one", 1.0, WALL0, [UNEVEN]]), "malformed"),     # seq not an int
    (msgspec.msgpack.encode([P.VERSION, 1, "soon", WALL0, [UNEVEN]]), "malformed"),      # t_apply not a number
    (msgspec.msgpack.encode([P.VERSION, 1, 1.0, WALL0, [UNEVEN, 7]]), "malformed"),      # an override not a string
    (msgspec.msgpack.encode([P.VERSION, 1, 1.0, WALL0, UNEVEN]), "malformed"),           # not a list
    (msgspec.msgpack.encode([P.VERSION, 1, 1.0]), "malformed"),                          # fields missing
    (msgspec.msgpack.encode([P.VERSION + 1, 1, 1.0, WALL0, [UNEVEN]]), "version"),
    (reconfigure(seq=0), "bad counter"),
    (reconfigure(seq=-3), "bad counter"),
    (reconfigure(t_apply=math.nan), "not finite"),
    (reconfigure(t_apply=math.inf), "not finite"),
    (reconfigure(t_apply=-1.0), "out of range"),
    (reconfigure(overrides=["no equals sign"]), "malformed"),
    (reconfigure(overrides=["a=\x00b"]), "malformed"),
    (reconfigure(overrides=[f"speeds.w2={j}" for j in range(P.MAX_OVERRIDES + 1)]), "malformed"),
    (reconfigure(overrides=["parameters.x=" + "1" * P.MAX_OVERRIDE_CHARS]), "malformed"),
    (b"\x95" + b"\x00" * P.MAX_RECONFIG_BYTES, "too large"),
])
def test_the_validator_drops_a_malformed_reconfiguration_and_says_why(payload, reason):
    v = P.Validator()
    assert v.reconfigure(payload) is None
    assert v.last == reason and v.rejected[reason] == 1


def test_the_validator_takes_a_well_formed_reconfiguration_and_config():
    v = P.Validator()
    msg = v.reconfigure(reconfigure())
    assert msg is not None and msg.seq == 1 and msg.overrides == [UNEVEN]
    cfg = P.encode(P.FleetConfig(P.VERSION, 1, 1.0, WALL0, 1.0, ["duration=20.0"], [UNEVEN]))
    assert v.fleet_config(cfg).base == ["duration=20.0"]
    assert v.fleet_config(P.encode(P.FleetConfig(P.VERSION, 1, 1.0, WALL0, 0.0, [], []))) is None  # time scale
    assert v.fleet_config(b"junk") is None and not v.rejected.keys() - {"malformed", "not finite"}


def test_only_the_formation_changes_live():
    base = load(CIRCLE)
    check_live(base, load(CIRCLE, [UNEVEN]))
    check_live(base, load(CIRCLE, ["speeds.w2=0.05", "groups[0].orbit.radius=0.3", "gains.kc2=2"]))
    split = ('groups=[{name = "a", count = 3, orbit = {type = "circle", radius = 0.24}, w2_offset = "2*pi*k/3"},'
             ' {name = "b", count = 2, orbit = {type = "circle", radius = 0.4}, w2_offset = "pi*k"}]')
    check_live(base, load(CIRCLE, [split]))  # group membership
    for override, key in [("robot.model=single_integrator", "robot.model"),
                          ("network.rate_hz=20", "network.rate_hz"),
                          ("graph={type = \"complete\"}", "graph.type"),
                          ("groups[0].count=6", "groups"),
                          ("tolerances.coord=0.1", "tolerances.coord"),
                          ("initial.w2=1.0", "initial.w2"),
                          ("groups[0].initial={w2 = 1.0}", "groups[0].initial")]:
        with pytest.raises(ScenarioError) as e:
            check_live(base, load(CIRCLE, [override]))
        assert e.value.key == key and "running fleet" in e.value.message


def test_each_command_carries_every_live_override_and_the_last_write_wins():
    assert merge(["speeds.w2=0.03", UNEVEN], ["speeds.w2=0.05"]) == [UNEVEN, "speeds.w2=0.05"]
    s = load(CIRCLE, merge(["groups[0].w2_offset=0", "speeds.w2=0.03"], [UNEVEN]))
    assert s.w2_ref == [0.0, 0.8, 1.6, 3.4, 4.6] and s.speeds[1] == 0.03


def test_a_process_applies_a_reconfiguration_at_its_first_tick_and_refuses_late_ones_replays_and_bad_ones():
    s = load(CIRCLE)
    period = 1.0 / s.spec.network.rate_hz
    r = Reconfigurations(s, lambda extra: load(CIRCLE, extra), period)
    assert first_tick(1.0, period) == 30 and first_tick(1.01, period) == 31
    assert r.receive([reconfigure(seq=1, t_apply=0.5)], tick=20) is None and r.validator.last == "too late"
    assert r.receive([reconfigure(seq=1, overrides=["robot.model=single_integrator"])], 20) is None
    assert r.validator.last == "invalid reconfiguration" and "robot.model" in r.last_problem
    assert r.receive([reconfigure(seq=1, overrides=["groups[0].w2_offset=nonsense(i)"])], 20) is None
    assert r.validator.last == "invalid reconfiguration"
    assert r.receive([b"junk", reconfigure(seq=1, t_apply=1.0)], 20).seq == 1
    assert r.due(29) is None
    msg, old, new = r.due(30)
    assert msg.seq == 1 and old is s and new.w2_ref == [0.0, 0.8, 1.6, 3.4, 4.6] and r.seq == 1
    assert r.receive([reconfigure(seq=1, t_apply=2.0)], 31) is None and r.validator.last == "replayed"
    assert dict(r.validator.rejected) == {"too late": 1, "invalid reconfiguration": 2, "malformed": 1,
                                          "replayed": 1}
    # the newest of several due wins; a process starting late takes the latest at once
    late = Reconfigurations(s, lambda extra: load(CIRCLE, extra), period)
    cfg = P.FleetConfig(P.VERSION, 2, 1.0, WALL0, 1.0, [], [UNEVEN, "speeds.w2=0.04"])
    assert late.restore(cfg, tick=300) is None
    assert late.due(300)[2].speeds[1] == 0.04 and late.seq == 2


def test_an_agent_started_after_two_speed_changes_takes_the_phase_the_running_fleet_has():
    s = load(CIRCLE)
    loader = lambda extra: load(CIRCLE, extra)  # noqa: E731
    store = ConfigStore(CIRCLE, s, [], 1.0)
    running = Agent(s, 2, 1.0, loader=loader)
    running.start(WALL0, 0)
    first = reconfigure(seq=1, t_apply=1.0, overrides=["speeds.w2=0.04"])
    second = reconfigure(seq=2, t_apply=2.0, overrides=["speeds.w2=0.03"])
    store.receive([first], 0.5)
    store.receive([second], 1.5)
    for k in range(70):
        t = k * running.period
        if k in (15, 45):
            running.accept_commands([first if k == 15 else second], t)
        running.reconfigure_due(k, t)
    s0 = s.speeds[1]
    assert running.phase[1] == pytest.approx((s0 - 0.04) * 1.0 + (0.04 - 0.03) * 2.0)
    # a restart at t = 10 s: the latest overrides alone would give (s0 - 0.03) * t_apply
    late = Agent(s, 2, 1.0, loader=loader)
    late.adopt(P.Validator().fleet_config(store.reply), 300)
    assert late.s.speeds[1] == 0.03 and late.phase == pytest.approx(running.phase)
    assert late.loop.phase == pytest.approx(running.phase)


def test_an_agent_and_the_monitor_switch_at_the_same_tick():
    s = load(CIRCLE)
    agent = Agent(s, 2, 1.0)
    agent.start(WALL0, 0)
    obs = Observer(s)
    obs.start_clock(0.0)
    old = agent.loop.ref
    switched = None
    for k in range(40):
        t = k * agent.period
        agent.estimator.update(t, tuple(s.target_motion.position(t)))
        if k == 10:
            agent.accept_commands([reconfigure(seq=1, t_apply=1.0)], t)
            obs.add_commands([reconfigure(seq=1, t_apply=1.0)])
            agent.accept_commands([reconfigure(seq=2, t_apply=0.2)], t)  # before this tick: refused
        agent.tick(k, t, WALL0 + t)
        state = msgspec.msgpack.decode(agent.state_payload(k, t, 0.0), type=P.State)
        if switched is None and agent.loop.ref != old:
            switched = k
            assert state.formation == 1
    assert switched == 30 and agent.loop.ref[1] == 1.6 and agent.rejected["too late"] == 1
    assert agent.links[0].ref[1] == 0.8 and agent.links[1].ref[1] == 3.4   # neighbours 1 and 3
    assert obs.formation_at(29).seq == 0 and obs.formation_at(30).seq == 1
    assert obs.events[-1][0] == pytest.approx(1.0)


def test_the_commander_refuses_a_change_that_cannot_be_applied_live_before_it_connects():
    for override, key in [("robot.model=single_integrator", "robot.model"), ("groups[0].count=7", "groups"),
                          ("groups[0].w2_offset=[1, 2]", "groups[0].w2_offset"), ("nosuch.key=1", "nosuch")]:
        # no router at this endpoint: it must not get that far
        out = subprocess.run([sys.executable, "-m", "dgvf.cli", "command", CIRCLE, "--set", override,
                              "--connect", "tcp/127.0.0.1:9", "--timeout", "1"],
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 2 and "refused" in out.stderr and key in out.stderr, out.stderr
