"""Quasi-static μ–λ points from slow slip sweeps.

A slow sweep of the slip ratio traces the quasi-static μ–λ curve (docs/model.md
§4, slip-commanded maneuvers), but not exactly: a dynamic friction lags
the slip, so the rising and the falling sweep give slightly different μ at
the same λ (by ≈ 2·τ·∂μ/∂s·|ds/dt| for a relaxation time τ).  Each point
here is therefore the mean of the observed μ over one bin of λ (width
``bin_width``) of one run, averaged with equal weight over the two sweep
directions (sign of ds/dt) when both pass through the bin — which cancels
the lag to first order; half their difference is kept as the *hysteresis*.
Sweep directions are told apart by the sign of dλ/dt, and only samples
where the slip ratio moves slower than ``max_slip_ratio_rate`` enter (the
maps of §3 depend on λ far more than on the speed, so a constant λ on a
decelerating roller is quasi-static even though s changes).  A bin that only
one direction passes is kept only where λ is practically still
(``steady_slip_ratio_rate``): its lag is not cancelled.

Only points outside transients (steps, reversals: see
:mod:`.friction_observation`) enter.  A model's points are computed by the
same averaging over the same samples of its observed μ
(:meth:`QuasiStaticPoints.model_points`), so that the comparison involves
no approximation of the binning.

Noise: each point's variance is σ²·τ/n per sweep direction (¼ of the sum
for a two-sided point), with σ² the scatter of the observed μ about a
straight line in time within each pass through a bin (the curve is smooth
on that scale; what is left is noise), τ the integrated autocorrelation
time of that scatter, both pooled per run, and n the samples in the bin.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .friction_observation import DEFAULT_MAX_SLIP_RATIO_RATE, FrictionObservation
from .least_squares import integrated_autocorrelation

FloatArray = NDArray[np.float64]

DEFAULT_BIN_WIDTH = 0.005
MINIMUM_BIN_SAMPLES = 5
#: A one-direction bin needs the slip ratio to move slower than this [1/s].
DEFAULT_STEADY_SLIP_RATIO_RATE = 0.002
#: Floor of a point's standard deviation: exact (simulated) data still have rounding-level scatter.
NOISE_FLOOR = 1e-7


@dataclass(frozen=True)
class _Point:
    observation: int
    directions: tuple[NDArray[np.int64], ...]  # member indices per sweep direction present
    weights: tuple[float, ...]  # weight of each direction's mean (sum 1)


@dataclass(frozen=True)
class QuasiStaticPoints:
    """Quasi-static points of a set of runs (module docstring).

    Attributes:
        observations: the observed runs the points come from.
        run_index: which observation each point belongs to.
        slip_ratio, slip_velocity, roller_speed: the point's mean λ, s [m/s], ω2 [rad/s].
        friction: the point's mean observed μ.
        variance: the noise variance of that mean.
        counts: samples averaged.
        two_sided: both sweep directions contributed.
        hysteresis: half the difference falling − rising sweep (NaN if one-sided).
        noise: per observation (σ, τ) of the scatter (module docstring).
    """

    observations: tuple[FrictionObservation, ...]
    run_index: NDArray[np.int64]
    slip_ratio: FloatArray
    slip_velocity: FloatArray
    roller_speed: FloatArray
    friction: FloatArray
    variance: FloatArray
    counts: NDArray[np.int64]
    two_sided: NDArray[np.bool_]
    hysteresis: FloatArray
    noise: tuple[tuple[float, float], ...]
    _points: tuple[_Point, ...] = field(repr=False, default=())

    def __len__(self) -> int:
        return int(self.friction.size)

    @property
    def standard_error(self) -> FloatArray:
        return np.sqrt(self.variance)

    def model_points(self, observed_series: Sequence[FloatArray]) -> FloatArray:
        """A model's points: its observed μ series (one per observation) averaged like the data."""
        if len(observed_series) != len(self.observations):
            raise ValueError(
                f"{len(observed_series)} series for {len(self.observations)} observations"
            )
        out = np.empty(len(self._points))
        for k, point in enumerate(self._points):
            series = observed_series[point.observation]
            out[k] = float(
                sum(
                    w * series[members].mean()
                    for w, members in zip(point.weights, point.directions, strict=True)
                )
            )
        return out

    def for_runs(self, indices: Sequence[int]) -> NDArray[np.bool_]:
        """Mask of the points of the given observations."""
        return np.isin(self.run_index, np.asarray(indices, dtype=np.int64))


def _contiguous(indices: NDArray[np.int64]) -> list[NDArray[np.int64]]:
    if indices.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(indices) != 1) + 1
    return np.split(indices, breaks)


def _scatter(
    observation: FrictionObservation, groups: list[NDArray[np.int64]]
) -> tuple[float, float]:
    """(σ, τ): the observed μ's scatter about a line in time within each contiguous pass, pooled."""
    deviations, lengths, dof = [], [], 0
    for members in groups:
        for segment in _contiguous(members):
            if segment.size < 4:
                continue
            t = observation.series_times[segment]
            y = observation.series_values[segment]
            coefficients = np.polyfit(t - t.mean(), y, 1)
            deviations.append(y - np.polyval(coefficients, t - t.mean()))
            lengths.append(segment.size)
            dof += segment.size - 2
    if dof <= 0:
        return NOISE_FLOOR, 1.0
    pooled = np.concatenate(deviations)
    sigma = max(NOISE_FLOOR, math.sqrt(float(pooled @ pooled) / dof))
    return sigma, integrated_autocorrelation(pooled, lengths)


def quasi_static_points(
    observations: Sequence[FrictionObservation],
    *,
    bin_width: float = DEFAULT_BIN_WIDTH,
    minimum_samples: int = MINIMUM_BIN_SAMPLES,
    max_slip_ratio_rate: float = DEFAULT_MAX_SLIP_RATIO_RATE,
    steady_slip_ratio_rate: float = DEFAULT_STEADY_SLIP_RATIO_RATE,
) -> QuasiStaticPoints:
    """Bin the quasi-static parts of the observed runs (module docstring).

    Raises:
        ValueError: bad bin width, or no quasi-static point at all.
    """
    if not (math.isfinite(bin_width) and bin_width > 0.0):
        raise ValueError(f"bin_width must be a positive slip ratio, got {bin_width!r}")
    points: list[_Point] = []
    noise: list[tuple[float, float]] = []
    columns: dict[str, list[float]] = {
        k: [] for k in ("lam", "s", "w2", "mu", "var", "n", "two", "hyst", "run")
    }
    for index, observation in enumerate(observations):
        ratio_rate = observation.series_slip_ratio_rate
        quiet = np.flatnonzero(
            ~observation.series_transient & (np.abs(ratio_rate) <= max_slip_ratio_rate)
        )
        lam = observation.series_slip_ratio
        bins = np.floor(lam[quiet] / bin_width).astype(np.int64)
        rising = ratio_rate[quiet] >= 0.0
        groups: dict[tuple[int, bool], NDArray[np.int64]] = {}
        for b in np.unique(bins):
            for direction in (True, False):
                members = quiet[(bins == b) & (rising == direction)]
                if members.size >= minimum_samples:
                    groups[(int(b), direction)] = members
        sigma, tau = _scatter(observation, list(groups.values()))
        noise.append((sigma, tau))
        for b in sorted({key[0] for key in groups}):
            present = [groups[(b, d)] for d in (True, False) if (b, d) in groups]
            rates = [float(np.mean(np.abs(ratio_rate[m]))) for m in present]
            if len(present) == 1 and rates[0] > steady_slip_ratio_rate:
                continue  # one direction only and still moving: its lag is not cancelled
            # Equal weights: a lag of the same size in both directions cancels.  (Weighting by the
            # slip rates would cancel a lag ∝ ds/dt exactly, but the lag also depends on the speed,
            # L_c/R1|ω1| for a distributed patch, which differs between the two passes of a sweep.)
            weights = [1.0 / len(present)] * len(present)
            means = [float(observation.series_values[m].mean()) for m in present]
            variances = [sigma * sigma * tau / m.size for m in present]
            points.append(_Point(index, tuple(present), tuple(weights)))
            columns["lam"].append(
                float(sum(w * lam[m].mean() for w, m in zip(weights, present, strict=True)))
            )
            columns["s"].append(
                float(
                    sum(
                        w * observation.series_slip_velocity[m].mean()
                        for w, m in zip(weights, present, strict=True)
                    )
                )
            )
            columns["w2"].append(
                float(
                    sum(
                        w * observation.series_roller_speed[m].mean()
                        for w, m in zip(weights, present, strict=True)
                    )
                )
            )
            columns["mu"].append(float(sum(w * mu for w, mu in zip(weights, means, strict=True))))
            columns["var"].append(
                float(sum(w * w * v for w, v in zip(weights, variances, strict=True)))
            )
            columns["n"].append(sum(m.size for m in present))
            columns["two"].append(len(present) == 2)
            columns["hyst"].append(0.5 * (means[1] - means[0]) if len(present) == 2 else math.nan)
            columns["run"].append(index)
    if not points:
        raise ValueError(
            "no quasi-static points: every sample is in a transient or sweeps faster than "
            f"|dλ/dt| = {max_slip_ratio_rate:g} 1/s, or no λ-bin has {minimum_samples} samples "
            "(record slower sweeps)"
        )
    return QuasiStaticPoints(
        observations=tuple(observations),
        run_index=np.array(columns["run"], dtype=np.int64),
        slip_ratio=np.array(columns["lam"]),
        slip_velocity=np.array(columns["s"]),
        roller_speed=np.array(columns["w2"]),
        friction=np.array(columns["mu"]),
        variance=np.array(columns["var"]),
        counts=np.array(columns["n"], dtype=np.int64),
        two_sided=np.array(columns["two"], dtype=bool),
        hysteresis=np.array(columns["hyst"]),
        noise=tuple(noise),
        _points=tuple(points),
    )
