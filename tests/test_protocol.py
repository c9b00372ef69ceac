"""Messages: small, versioned, validated; a bad message is counted and dropped, never raised."""

import json
import math
import os
import time

import msgspec
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dgvf.runtime import protocol as p


def coord(**kw):
    base = dict(v=p.VERSION, id=3, inc=0xBEEF, seq=17, t_sim=1.25, t_wall=1.7e9, w=[12.5, -3.25])
    base.update(kw)
    return p.Coord(**base)


def test_a_coordination_message_is_small_and_holds_only_w_id_counters_and_times():
    raw = p.encode(coord())
    assert len(raw) < 64
    assert msgspec.msgpack.decode(raw) == [p.VERSION, 3, 0xBEEF, 17, 1.25, 1.7e9, [12.5, -3.25]]
    assert p.Validator().coord(raw, sender=3, m=2) == coord()
    worst = p.encode(coord(id=10**6, inc=2**32 - 1, seq=2**40, w=[1e300, -1e300]))
    assert len(worst) < p.MAX_COORD_BYTES


@pytest.mark.parametrize("payload, sender, reason", [
    (p.encode(coord(id=4)), 3, "sender does not match key"),
    (p.encode(coord(v=1)), 3, "version"),
    (p.encode(coord(w=[math.nan, 0.0])), 3, "not finite"),
    (p.encode(coord(w=[1.0])), 3, "wrong length"),
    (p.encode(coord(w=[1.0, 2.0, 3.0])), 3, "wrong length"),
    (p.encode(coord(t_sim=math.inf)), 3, "not finite"),
    (p.encode(coord(seq=-1)), 3, "bad counter"),
    (p.encode(coord(inc=2**32)), 3, "bad counter"),
    (b"\x93\x01\x02\x03", 3, "malformed"),
    (msgspec.msgpack.encode([2, 3, 1, 17, 1.0, 2.0, ["w1", 0.0]]), 3, "malformed"),
    (b"\x00" * 200, 3, "too large"),
])
def test_bad_messages_are_counted_by_reason(payload, sender, reason):
    v = p.Validator()
    assert v.coord(payload, sender, 2) is None
    assert v.rejected == {reason: 1} and v.last == reason


@pytest.mark.parametrize("payload, reason", [
    (b"nan", "not finite"), (b"inf", "not finite"), (b"-inf", "not finite"), (b"soon", "malformed"),
    (b"\xff\xfe", "malformed"), (b"1" * 100, "too large"),
])
def test_a_start_signal_that_is_not_a_finite_time_is_refused(payload, reason):
    v = p.Validator()
    assert v.epoch(payload) is None and v.rejected == {reason: 1}
    assert v.epoch(b"1765000000.25") == 1765000000.25


def test_with_the_run_key_only_the_launchers_start_signal_and_events_are_believed():
    """The launcher tags its epoch reply and its events under the run key (dgvf.runtime.signing):
    a believable epoch or event from anyone else, an old run's tag, or another fleet's, is refused."""
    from dgvf.runtime import signing

    key, other = bytes.fromhex(signing.new_key()), bytes.fromhex(signing.new_key())
    reply = signing.epoch_reply(1765000000.25, "circle", key)
    v = p.Validator()
    assert v.epoch(reply, key, "circle") == 1765000000.25
    assert v.epoch(reply) == 1765000000.25                       # a process without the key reads it too
    for forged in (b"1765000000.25", signing.epoch_reply(1765000000.25, "circle", other),
                   signing.epoch_reply(1765000000.25, "star", key), reply.replace(b"25 ", b"26 ")):
        assert v.epoch(forged, key, "circle") is None and v.last == "not from the launcher"
    assert v.epoch(b"1765000000.25 zz", key, "circle") is None and v.last == "malformed"
    assert len(reply) <= p.MAX_EPOCH_BYTES
    event = p.Event(p.VERSION, 10.0, 1765000010.0, 0, "kill", "start", [2], "fault 0 starts")
    signed = p.signed_event(event, "circle", key)
    assert v.event_from(p.encode(signed), key, "circle") == signed
    assert v.event_from(p.encode(event), None, "circle") == event  # without a key: as before
    early_heal = msgspec.structs.replace(signed, phase="heal")      # a stranger edits a real one
    for forged in (event, p.signed_event(event, "circle", other), early_heal):
        assert v.event_from(p.encode(forged), key, "circle") is None and v.last == "not from the launcher"
    assert v.rejected["not from the launcher"] == 7


def test_keys_and_ids():
    k = p.Keys("swarm-1")
    assert k.coord(5) == "dgvf/swarm-1/agent/5/coord"
    assert p.Keys.agent_id(k.state(12)) == 12
    assert p.Keys.agent_id(k.alive("agent", 7)) == 7
    assert p.Keys.agent_id(k.pose("target")) is None


def test_histogram_quantiles():
    h = p.empty_histogram()
    for ms in [1.0] * 50 + [10.0] * 49 + [1000.0]:
        h[p.latency_bin(ms)] += 1
    assert 0.9 < p.histogram_quantile(h, 0.5) < 1.3
    assert 8 < p.histogram_quantile(h, 0.99) < 13
    assert p.histogram_quantile(p.empty_histogram(), 0.5) is None


def test_information_age_is_counted_in_whole_periods():
    h = p.empty_age_histogram()
    for age_s in [0.04] * 98 + [0.08] + [0.12]:  # values used one, two or three 40 ms ticks old
        h[p.age_bin(age_s / 0.04)] += 1
    assert p.age_quantile(h, 0.5, 40.0) == 40.0
    assert p.age_quantile(h, 0.99, 40.0) == 80.0  # exact: a log bin would have said ~90
    assert p.age_quantile(h, 1.0, 40.0) == 120.0
    assert p.age_bin(1e6) == p.AGE_BINS - 1 and p.age_bin(-1) == 0
    assert p.age_quantile(p.empty_age_histogram(), 0.5, 40.0) is None


def link_stats(**kw):
    base = dict(sender=2, received=10, lost=0, rejected=0, dropped_by_faults=0, duplicated=0, stale=0,
                latency=p.empty_histogram(), age=p.empty_age_histogram())
    base.update(kw)
    return p.LinkStats(**base)


def stats(links, **kw):
    base = dict(v=p.VERSION, id=1, inc=5, t_sim=0.0, t_wall=0.0, ticks=10, late_ticks=0, skipped_ticks=0,
                sent=10, guard_events=0, filtered=0, sidesteps=0, rejected={"from the future": 2}, links=links)
    base.update(kw)
    return p.Stats(**base)


@pytest.mark.parametrize("bad, reason", [
    (dict(age=[0] * 3), "wrong length"), (dict(latency=[1]), "wrong length"), (dict(lost=-1), "bad counter"),
    (dict(age=[-1] * p.AGE_BINS), "bad counter")])
def test_stats_with_malformed_link_counters_are_dropped(bad, reason):
    v = p.Validator()
    ok = stats([link_stats()])
    assert v.stats(p.encode(ok), 1) == ok
    assert v.stats(p.encode(stats([link_stats(**bad)])), 1) is None
    assert v.rejected == {reason: 1}


def test_stats_with_a_forged_rejection_table_are_dropped():
    v = p.Validator()
    assert v.stats(p.encode(stats([], rejected={"x" * 41: 1})), 1) is None
    assert v.stats(p.encode(stats([], rejected={"a": -3})), 1) is None
    assert v.stats(p.encode(stats([], rejected={str(k): 1 for k in range(40)})), 1) is None


# --- fuzzing: every decoder, payloads of any content ------------------------------------------------
# DGVF_FUZZ_EXAMPLES sets the count per decoder (bench/fuzz.py runs 1e5); the suite runs a sample.
FUZZ = int(os.environ.get("DGVF_FUZZ_EXAMPLES", "500"))
_atom = st.one_of(st.integers(min_value=-2**63, max_value=2**64 - 1), st.floats(), st.text(max_size=6),
                  st.binary(max_size=6), st.booleans(), st.none())
_value = st.one_of(_atom, st.lists(_atom, max_size=4), st.dictionaries(st.text(max_size=4), _atom, max_size=3))
# msgpack arrays whose head is a valid version, so decoding goes past the first checks
_shaped = st.lists(_value, min_size=4, max_size=14).map(lambda xs: msgspec.msgpack.encode([p.VERSION, *xs]))
PAYLOADS = st.one_of(st.binary(max_size=120), _shaped, st.lists(_value, max_size=12).map(msgspec.msgpack.encode))
_INT = st.integers(min_value=-2**63, max_value=2**64 - 1)


def _field(info) -> st.SearchStrategy:
    """Values of a field's type, of any size: what a message of that shape could carry."""
    mi = msgspec.inspect
    if isinstance(info, mi.IntType):
        return st.one_of(_INT, st.integers(min_value=-3, max_value=3))
    if isinstance(info, mi.FloatType):
        return st.floats()
    if isinstance(info, mi.BoolType):
        return st.booleans()
    if isinstance(info, mi.StrType):
        return st.text(max_size=50)
    if isinstance(info, mi.ListType):
        return st.lists(_field(info.item_type), max_size=70)
    if isinstance(info, mi.DictType):
        return st.dictionaries(st.text(max_size=45), _field(info.value_type), max_size=35)
    if isinstance(info, mi.StructType):
        return st.tuples(*(_field(f.type) for f in info.fields)).map(list)
    return _value


def shaped_like(struct) -> st.SearchStrategy[bytes]:
    """msgpack arrays with the struct's fields and types, the version right, values hostile."""
    fields = msgspec.inspect.type_info(struct).fields
    rest = st.tuples(*(_field(f.type) for f in fields[1:]))
    return rest.map(lambda xs: msgspec.msgpack.encode([p.VERSION, *xs]))


SHAPES = {"coord": p.Coord, "pose": p.Pose, "state": p.State, "stats": p.Stats, "event": p.Event,
          "robot pose": p.RobotPose, "command": p.Command, "sensed": p.Sensed, "leader": p.Leader,
          "plant status": p.PlantStatus}
DECODERS = {
    "coord": lambda v, b: v.coord(b, 3, 2),
    "pose": lambda v, b: v.pose(b, 2),
    "state": lambda v, b: v.state(b, 3, 3, 2),
    "stats": lambda v, b: v.stats(b, 3),
    "event": lambda v, b: v.event(b),
    "epoch": lambda v, b: v.epoch(b),
    "robot pose": lambda v, b: v.robot_pose(b, 3, 2),
    "command": lambda v, b: v.command(b, 3, 2),
    "sensed": lambda v, b: v.sensed(b, 3, 2),
    "leader": lambda v, b: v.leader(b),
    "reconfigure": lambda v, b: v.reconfigure(b),
    "fleet config": lambda v, b: v.fleet_config(b),
    "plant status": lambda v, b: v.plant_status(b, 3),
}


@pytest.mark.parametrize("name", sorted(DECODERS))
def test_no_payload_makes_a_decoder_raise(name):
    decode = DECODERS[name]
    v = p.Validator()
    seen = [0]

    payloads = st.one_of(PAYLOADS, shaped_like(SHAPES[name]), shaped_like(SHAPES[name])) if name in SHAPES \
        else PAYLOADS

    # too_slow: hypothesis times its first examples, and a 1e5 run (bench/fuzz.py) is long by design
    @settings(max_examples=FUZZ, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
    @given(payloads)
    def fuzz(payload):
        seen[0] += 1
        before = sum(v.rejected.values())
        msg = decode(v, payload)
        assert (msg is None) == (sum(v.rejected.values()) == before + 1)  # dropped means counted

    t0 = time.perf_counter()
    fuzz()
    assert seen[0] >= FUZZ
    if report := os.environ.get("DGVF_FUZZ_REPORT"):  # bench/fuzz.py collects these
        with open(report, "a") as fh:
            fh.write(json.dumps({"decoder": name, "payloads": seen[0], "seconds": time.perf_counter() - t0,
                                 "rejected": dict(v.rejected)}) + "\n")


def test_the_plants_status_round_trips_and_a_pair_or_an_engine_that_is_not_one_is_refused():
    msg = p.PlantStatus(p.VERSION, 7, 1, 2.0, 1.7e9, "mujoco", 12.5, 0, 0, 0.1, 1.0, [[0, 2, 1]], 0.06, 0)
    v = p.Validator()
    assert v.plant_status(p.encode(msg), 3) == msg
    assert v.plant_status(p.encode(msgspec.structs.replace(msg, collisions=[[2, 0, 1]])), 3) is None
    assert v.last == "wrong length"
    assert v.plant_status(p.encode(msgspec.structs.replace(msg, engine="bullet")), 3) is None
    assert v.last == "malformed"
    assert v.plant_status(p.encode(msgspec.structs.replace(msg, behind=-1)), 3) is None
    assert v.last == "bad counter"
    assert v.plant_status(p.encode(msgspec.structs.replace(msg, contact_time=math.inf)), 3) is None
    assert v.last == "not finite"
