"""Injected faults behave as netem's, are seeded per link, and repeat."""

import itertools
import statistics

import pytest

from dgvf.core.scenario import schema as sc
from dgvf.runtime.faults import LinkImpairment, LinkSpec, gemodel_mean_loss, link_spec


def run(spec, n=20000, seed=1, receiver=0, sender=1, scale=1.0):
    imp = LinkImpairment(spec, seed, receiver, sender, scale)
    return [imp.admit(100.0) for _ in range(n)], imp


def test_bernoulli_loss_rate_and_repeatability():
    out, imp = run(LinkSpec(loss=sc.Loss(percent=20.0)))
    lost = sum(1 for t in out if not t)
    assert lost == imp.dropped
    assert abs(lost / len(out) - 0.20) < 0.01
    again, _ = run(LinkSpec(loss=sc.Loss(percent=20.0)))
    assert again == out
    other, _ = run(LinkSpec(loss=sc.Loss(percent=20.0)), sender=2)  # another link, another pattern
    assert other != out


def test_gilbert_elliott_loss_and_bursts():
    # netem's example: gemodel 5% 30%: 14.3 % lost in bursts of 3.3 on average
    out, _ = run(LinkSpec(loss_gemodel=sc.LossGemodel(p=5.0, r=30.0)), n=100000)
    losses = [not t for t in out]
    rate = sum(losses) / len(losses)
    assert gemodel_mean_loss(5.0, 30.0) == pytest.approx(0.1429, abs=1e-3)
    assert abs(rate - 0.1429) < 0.01
    bursts, run_len = [], 0
    for lost in losses:
        if lost:
            run_len += 1
        elif run_len:
            bursts.append(run_len)
            run_len = 0
    assert 2.8 < statistics.mean(bursts) < 3.8


def test_uniform_delay_with_jitter_in_wall_time():
    out, _ = run(LinkSpec(delay=sc.Delay(time_ms=100.0, jitter_ms=20.0)), scale=2.0)
    delays = [t[0] - 100.0 for t in out]
    assert min(delays) >= 0.040 - 1e-9 and max(delays) <= 0.060 + 1e-9  # 80-120 ms at 2x speed
    assert statistics.mean(delays) == pytest.approx(0.050, abs=0.001)


@pytest.mark.parametrize("dist", ["normal", "pareto", "paretonormal"])
def test_other_delay_distributions_have_the_given_mean_and_no_negative_delays(dist):
    out, _ = run(LinkSpec(delay=sc.Delay(time_ms=50.0, jitter_ms=10.0, distribution=dist)))
    delays = [t[0] - 100.0 for t in out]
    assert min(delays) >= 0.0
    assert statistics.mean(delays) == pytest.approx(0.050, abs=0.002)


def test_correlation_makes_consecutive_delays_similar():
    out, _ = run(LinkSpec(delay=sc.Delay(time_ms=100.0, jitter_ms=50.0, correlation_pct=90.0)))
    d = [t[0] for t in out]
    steps = statistics.mean(abs(a - b) for a, b in itertools.pairwise(d))
    free, _ = run(LinkSpec(delay=sc.Delay(time_ms=100.0, jitter_ms=50.0)))
    f = [t[0] for t in free]
    assert steps < 0.3 * statistics.mean(abs(a - b) for a, b in itertools.pairwise(f))


def test_duplicate_and_reorder():
    out, imp = run(LinkSpec(duplicate=sc.Duplicate(percent=10.0)))
    assert abs(imp.duplicated / len(out) - 0.10) < 0.01 and all(len(t) in (1, 2) for t in out)
    out, _ = run(LinkSpec(delay=sc.Delay(time_ms=100.0), reorder=sc.Reorder(percent=25.0, gap=5)))
    immediate = sum(1 for t in out if t[0] == 100.0)
    # netem: after gap - 1 delayed packets, each packet goes out at once with probability p until
    # one does, so 1 / (gap - 1 + 1/p) of them skip the delay: 1/8 here.
    assert immediate / len(out) == pytest.approx(1 / 8, abs=0.01)


def test_link_overrides_apply_to_the_named_links_only():
    faults = sc.Faults(loss=sc.Loss(percent=5.0),
                       links=[sc.LinkOverride(to=[0], from_=[1], loss=sc.Loss(percent=50.0))])
    assert link_spec(faults, 0, 1).loss.percent == 50.0
    assert link_spec(faults, 0, 2).loss.percent == 5.0
    assert link_spec(faults, 1, 0).loss.percent == 5.0
    assert not link_spec(None, 0, 1).active
