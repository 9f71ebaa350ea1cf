"""LatencyRing: percentiles of the most recent samples only."""

import math

import numpy as np
import pytest

from tirebench_model.timing import LatencyRing


def test_percentiles_in_microseconds():
    ring = LatencyRing(capacity=1000)
    for k in range(1, 101):
        ring.add(k * 1e-6)
    p50, p99 = ring.percentiles_us(50, 99)
    assert p50 == pytest.approx(np.percentile(np.arange(1, 101), 50))
    assert p99 == pytest.approx(np.percentile(np.arange(1, 101), 99))


def test_only_the_newest_samples_count():
    ring = LatencyRing(capacity=10)
    for _ in range(50):
        ring.add(1.0)
    for _ in range(10):
        ring.add(2e-6)
    assert len(ring) == 10
    assert ring.percentiles_us(100) == [pytest.approx(2.0)]


def test_empty_and_cleared():
    ring = LatencyRing(capacity=3)
    assert all(math.isnan(v) for v in ring.percentiles_us(50, 99))
    ring.add(1e-3)
    ring.clear()
    assert len(ring) == 0
    with pytest.raises(ValueError, match="capacity"):
        LatencyRing(0)
