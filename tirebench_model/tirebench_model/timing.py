"""Timing figures of a running plant: tick lateness and command round trip.

Kept as a ring of the most recent samples, so a long real-time run reports
current percentiles at constant memory.  ROS-free; the plant node feeds it and
publishes the summary on /diagnostics (the benchmarks read it there).
"""

from __future__ import annotations

import numpy as np


class LatencyRing:
    """The last ``capacity`` durations [s]; percentiles in microseconds."""

    def __init__(self, capacity: int = 10_000) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be at least 1, got {capacity}")
        self._values = np.zeros(capacity)
        self._count = 0

    def add(self, seconds: float) -> None:
        self._values[self._count % self._values.size] = seconds
        self._count += 1

    def __len__(self) -> int:
        return min(self._count, self._values.size)

    def clear(self) -> None:
        self._count = 0

    def percentiles_us(self, *quantiles: float) -> list[float]:
        """The given percentiles (0–100) of the kept samples [µs]; NaN when empty."""
        if not len(self):
            return [float("nan")] * len(quantiles)
        kept = self._values[: len(self)]
        return [float(v) * 1e6 for v in np.percentile(kept, quantiles)]
