"""Peaks of the controller's steady-state map along a maneuver (docs/model.md §4).

The peak of μ̂_ss at a roller speed (:meth:`FrictionModel.peak`: the first
local maximum of |μ̂_ss| going out from s = 0, or the value at the search
bound) bounds the stable branch on which the slip reference is taken, and
|μ_d| must stay below it.  One exact peak is a search of its own (≈ 3 ms for
``lugre_distributed``), far too slow to repeat at every 1 ms sample of a
10 s maneuver, and it is not a smooth function of speed (the traction peak
reaches the search bound above ≈ 11 m/s on ``bench``, the braking one the
locked wheel below ≈ 3.5 m/s), so it is not interpolated globally either.

:class:`FrictionPeakTable` therefore computes exact peaks on a grid of roller
speeds spanning the maneuver (every 0.05 m/s of surface speed by default)
and interpolates linearly between them.  The interpolated peak is used for
two things only, each of which is made exact where it matters:

* as the far end of the root bracket — the inversion checks that the map
  there is beyond the demand, and asks for the exact peak where it is not;
* to screen the friction margin — the feasibility check re-evaluates the
  worst sample with the exact peak.

Speeds outside the grid get exact (memoised) peaks.  :class:`PeakCache`
offers the same interface with exact peaks only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tirebench_model.friction.base import FrictionModel, FrictionPeak

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Surface-speed spacing of the table [m/s].
DEFAULT_SPEED_STEP = 0.05


@dataclass(frozen=True)
class PeakValues:
    """Peaks at an array of samples (the FrictionPeak fields, vectorised)."""

    slip_velocity: FloatArray
    friction_coefficient: FloatArray
    is_local_maximum: BoolArray


class PeakCache:
    """Exact peaks, memoised per exact (ω2, direction): no interpolation at all.

    For callers that invert one sample at a time at speeds that repeat (a
    controller's modified slip reference, a constant-speed maneuver).  Offers
    the same :meth:`lookup`/:meth:`exact` pair as :class:`FrictionPeakTable`.
    """

    def __init__(self, friction_map: FrictionModel) -> None:
        self.friction_map = friction_map
        self._exact: dict[tuple[float, int], FrictionPeak] = {}

    def exact(self, roller_speed: float, direction: int) -> FrictionPeak:
        """The model's own peak at one speed (memoised on the exact float)."""
        key = (float(roller_speed), int(direction))
        peak = self._exact.get(key)
        if peak is None:
            peak = self.friction_map.peak(key[0], key[1])
            self._exact[key] = peak
        return peak

    __call__ = exact

    def lookup(self, roller_speed: ArrayLike, direction: ArrayLike) -> PeakValues:
        """Exact peaks at each (ω2, direction ±1)."""
        omega2, sign = np.broadcast_arrays(
            np.asarray(roller_speed, dtype=float), np.asarray(direction, dtype=int)
        )
        peaks = [
            self.exact(float(w), int(d)) for w, d in zip(omega2.ravel(), sign.ravel(), strict=True)
        ]
        return PeakValues(
            np.array([p.slip_velocity for p in peaks], dtype=float).reshape(omega2.shape),
            np.array([p.friction_coefficient for p in peaks], dtype=float).reshape(omega2.shape),
            np.array([p.is_local_maximum for p in peaks], dtype=bool).reshape(omega2.shape),
        )


class FrictionPeakTable:
    """Exact peaks on a roller-speed grid, linear in between (module docstring).

    Args:
        friction_map: the controller's friction model μ̂.
        roller_radius: R2 [m] (to express the grid step in surface speed).
        roller_speed_range: (ω2_low, ω2_high) [rad/s] the table must cover;
            a degenerate range (a constant-speed maneuver) gives one node.
        speed_step: grid spacing in surface speed [m/s].
    """

    def __init__(
        self,
        friction_map: FrictionModel,
        roller_radius: float,
        roller_speed_range: tuple[float, float],
        speed_step: float = DEFAULT_SPEED_STEP,
    ) -> None:
        low, high = (float(x) for x in roller_speed_range)
        if not (math.isfinite(low) and math.isfinite(high) and 0.0 < low <= high):
            raise ValueError(
                "peak table: roller speed range must satisfy 0 < low ≤ high, got "
                f"{roller_speed_range!r}"
            )
        if not speed_step > 0.0:
            raise ValueError(f"peak table: speed_step must be > 0 m/s, got {speed_step!r}")
        self.friction_map = friction_map
        step = speed_step / roller_radius
        count = max(1, int(math.ceil((high - low) / step)))
        self.nodes = np.linspace(low, high, count + 1) if high > low else np.array([low])
        self._tables: dict[int, PeakValues] = {}
        self._exact_peaks = PeakCache(friction_map)

    def exact(self, roller_speed: float, direction: int) -> FrictionPeak:
        """The model's own peak at one speed (memoised on the exact float)."""
        return self._exact_peaks.exact(roller_speed, direction)

    def _table(self, direction: int) -> PeakValues:
        table = self._tables.get(direction)
        if table is None:
            peaks = [self.exact(w, direction) for w in self.nodes]
            table = PeakValues(
                np.array([p.slip_velocity for p in peaks]),
                np.array([p.friction_coefficient for p in peaks]),
                np.array([p.is_local_maximum for p in peaks]),
            )
            self._tables[direction] = table
        return table

    def lookup(self, roller_speed: ArrayLike, direction: ArrayLike) -> PeakValues:
        """Peaks at each (ω2, direction ±1): interpolated on the grid, exact off it."""
        omega2, sign = np.broadcast_arrays(
            np.asarray(roller_speed, dtype=float), np.asarray(direction, dtype=int)
        )
        slip = np.empty(omega2.shape)
        mu = np.empty(omega2.shape)
        local = np.empty(omega2.shape, dtype=bool)
        nodes = self.nodes
        on_grid = (omega2 >= nodes[0]) & (omega2 <= nodes[-1])
        for d in (-1, 1):
            chosen = on_grid & (sign == d)
            if not np.any(chosen):
                continue
            table = self._table(d)
            w = omega2[chosen]
            if nodes.size == 1:
                slip[chosen], mu[chosen], local[chosen] = (
                    table.slip_velocity[0],
                    table.friction_coefficient[0],
                    table.is_local_maximum[0],
                )
                continue
            slip[chosen] = np.interp(w, nodes, table.slip_velocity)
            mu[chosen] = np.interp(w, nodes, table.friction_coefficient)
            right = np.clip(np.searchsorted(nodes, w, side="right"), 1, nodes.size - 1)
            local[chosen] = table.is_local_maximum[right - 1] & table.is_local_maximum[right]
        for index in zip(*np.nonzero(~on_grid), strict=True):
            peak = self.exact(float(omega2[index]), int(sign[index]))
            slip[index], mu[index], local[index] = (
                peak.slip_velocity,
                peak.friction_coefficient,
                peak.is_local_maximum,
            )
        return PeakValues(slip, mu, local)
