"""Messages: small, versioned, validated; a bad message is counted and dropped, never raised."""

import math

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dgvf.runtime import protocol as p


def coord(**kw):
    base = dict(v=p.VERSION, id=3, seq=17, t_sim=1.25, t_wall=1.7e9, w1=12.5, w2=-3.25)
    base.update(kw)
    return p.Coord(**base)


def test_a_coordination_message_is_small_and_holds_only_w_id_seq_and_times():
    raw = p.encode(coord())
    assert len(raw) < p.MAX_COORD_BYTES
    assert msgspec.msgpack.decode(raw) == [p.VERSION, 3, 17, 1.25, 1.7e9, 12.5, -3.25]
    assert p.Validator().coord(raw, sender=3) == coord()


@pytest.mark.parametrize("payload, sender, reason", [
    (p.encode(coord(id=4)), 3, "sender does not match key"),
    (p.encode(coord(v=2)), 3, "version"),
    (p.encode(coord(w1=math.nan)), 3, "out of range"),
    (p.encode(coord(t_sim=math.inf)), 3, "out of range"),
    (p.encode(coord(seq=-1)), 3, "out of range"),
    (b"\x93\x01\x02\x03", 3, "malformed"),
    (msgspec.msgpack.encode([1, 3, 17, 1.0, 2.0, "w1", 0.0]), 3, "malformed"),
    (b"\x00" * 200, 3, "too large"),
])
def test_bad_messages_are_counted_by_reason(payload, sender, reason):
    v = p.Validator()
    assert v.coord(payload, sender) is None
    assert v.rejected == {reason: 1}


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=120))
def test_random_bytes_never_raise(data):
    v = p.Validator()
    v.coord(data, 0)
    v.pose(data, 2)
    v.state(data, 0, 3)
    v.stats(data, 0)
    assert sum(v.rejected.values()) <= 4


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


@pytest.mark.parametrize("bad", [dict(age=[0] * 3), dict(latency=[1]), dict(lost=-1), dict(age=[-1] * p.AGE_BINS)])
def test_stats_with_malformed_link_counters_are_dropped(bad):
    v = p.Validator()
    ok = p.Stats(p.VERSION, 1, 0.0, 0.0, 10, 0, 0, 10, 0, [link_stats()])
    assert v.stats(p.encode(ok), 1) == ok
    raw = p.encode(p.Stats(p.VERSION, 1, 0.0, 0.0, 10, 0, 0, 10, 0, [link_stats(**bad)]))
    assert v.stats(raw, 1) is None
    assert v.rejected == {"out of range": 1}
