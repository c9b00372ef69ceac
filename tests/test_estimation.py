import math

import pytest

from dgvf.core.estimation import TargetEstimator


def test_exact_for_uniformly_accelerated_motion():
    est = TargetEstimator(2, window=0.5, order=2)
    for k in range(100):
        t = k / 200
        est.update(t, (0.1 + 0.05 * t + 0.01 * t * t, -0.2 * t))
    p, v = est.estimate(0.5)
    t_last = 99 / 200
    assert v[0] == pytest.approx(0.05 + 0.02 * t_last, abs=1e-9)
    assert v[1] == pytest.approx(-0.2, abs=1e-9)
    assert p[1] == pytest.approx(-0.2 * 0.5, abs=1e-9)


def test_window_and_ordering():
    est = TargetEstimator(2, window=0.1, order=1)
    assert est.update(1.0, (0.0, 0.0))
    assert not est.update(1.0, (5.0, 5.0))  # duplicate time ignored
    assert not est.update(0.5, (5.0, 5.0))  # older sample ignored
    for k in range(1, 50):
        est.update(1.0 + k * 0.01, (k * 0.01, 0.0))
    assert len(est.samples) <= 11
    assert est.estimate(1.49)[1][0] == pytest.approx(1.0)


def test_a_single_sample_gives_zero_velocity():
    est = TargetEstimator(3)
    est.update(0.0, (1.0, 2.0, 3.0))
    assert est.estimate(1.0) == ((1.0, 2.0, 3.0), (0.0, 0.0, 0.0))
    assert math.isclose(est.latest()[2], 3.0)
