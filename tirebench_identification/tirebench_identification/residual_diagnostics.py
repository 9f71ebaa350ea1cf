"""Is what is left after a fit noise, or structure the model missed?

A model that describes the data leaves residuals that look like the
measurement noise: no trend along the slip ratio, no long stretches of one
sign, no correlation beyond the noise's own.  A model forced onto data it
cannot describe leaves structure — which these tests report with p-values
instead of a good-looking RMS:

``binned residual means vs λ``
    The residuals grouped into bins of the slip ratio; each bin's mean over
    its standard error (the bin's scatter, corrected for the residuals'
    autocorrelation time τ: SE = sd·√(τ/n)).  Under "noise only" the
    z-scores are ≈ N(0, 1) and Σ z² ~ χ²(bins).
``runs test`` (Wald–Wolfowitz)
    The number of runs of equal sign in the residuals ordered by λ (within
    each run of the bench, then pooled) against its distribution for
    randomly ordered signs: too few runs means stretches of one sign.
``lag-1 autocorrelation`` and ``Ljung–Box``
    Of the residual sequence in time, per segment: the fits keep points a
    smoothing window apart, so noise alone leaves |ρ₁| ≲ 3/√m; a missed
    transient leaves ρ₁ near 1.

Verdict: ``structured`` when any of the p-values is below
:data:`SIGNIFICANCE` (10⁻³: with several tests per fit, a lower threshold
than the usual 5 % keeps false alarms rare).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from .least_squares import integrated_autocorrelation

FloatArray = NDArray[np.float64]

SIGNIFICANCE = 1e-3


@dataclass(frozen=True)
class BinnedResiduals:
    """Residual means per slip-ratio bin.

    Attributes:
        edges: bin edges in λ (bins + 1).
        centres: λ at each bin's mean.
        means, standard_errors, counts: per bin (bins with fewer than 3 points dropped).
        z: means / standard errors.
        chi_square, p_value: Σ z² and its χ²(bins) tail probability.
    """

    edges: FloatArray
    centres: FloatArray
    means: FloatArray
    standard_errors: FloatArray
    counts: NDArray[np.int64]
    z: FloatArray
    chi_square: float
    p_value: float


@dataclass(frozen=True)
class ResidualDiagnostics:
    """The tests of the module docstring on one fit's (or one validation's) residuals.

    Attributes:
        count: residuals tested.
        rms: their RMS, in the units given (μ for the fits' reports).
        binned: the binned means vs λ.
        runs, expected_runs, runs_p_value: the runs test.
        lag1_autocorrelation: ρ₁ pooled over segments; ``lag1_p_value`` its two-sided p.
        ljung_box, ljung_box_p_value: Q over lags 1…10 and its χ²(10) tail.
        autocorrelation_time: τ of the residuals (initial positive sequence).
    """

    count: int
    rms: float
    binned: BinnedResiduals
    runs: int
    expected_runs: float
    runs_p_value: float
    lag1_autocorrelation: float
    lag1_p_value: float
    ljung_box: float
    ljung_box_p_value: float
    autocorrelation_time: float

    @property
    def p_values(self) -> dict[str, float]:
        return {
            "binned means vs λ": self.binned.p_value,
            "runs test": self.runs_p_value,
            "lag-1 autocorrelation": self.lag1_p_value,
            "Ljung–Box": self.ljung_box_p_value,
        }

    @property
    def structured(self) -> bool:
        """True when some test rejects "noise only" at :data:`SIGNIFICANCE`."""
        return any(p < SIGNIFICANCE for p in self.p_values.values() if math.isfinite(p))

    def describe(self) -> str:
        worst = max(self.binned.z, key=abs) if self.binned.z.size else float("nan")
        verdict = (
            "STRUCTURED (the model misses something)"
            if self.structured
            else "consistent with noise"
        )
        return (
            f"residuals: {verdict}; RMS {self.rms:.4g} over {self.count} points; binned means vs "
            "λ: "
            f"χ² = {self.binned.chi_square:.1f} over {self.binned.z.size} bins (p = "
            f"{self.binned.p_value:.2g}, "
            f"largest |z| = {abs(worst):.1f}); runs {self.runs} vs {self.expected_runs:.1f} "
            "expected "
            f"(p = {self.runs_p_value:.2g}); lag-1 autocorrelation "
            f"{self.lag1_autocorrelation:+.2f} "
            f"(p = {self.lag1_p_value:.2g}); Ljung–Box Q = {self.ljung_box:.1f} (p = "
            f"{self.ljung_box_p_value:.2g}); "
            f"τ = {self.autocorrelation_time:.2f}"
        )


def runs_test(signs_in_order: Sequence[FloatArray]) -> tuple[int, float, float]:
    """(runs, expected runs, two-sided p) of the Wald–Wolfowitz test, pooled over sequences."""
    runs = 0
    mean = 0.0
    variance = 0.0
    for values in signs_in_order:
        v = np.asarray(values, dtype=float)
        v = v[v != 0.0]
        positive, negative = int(np.sum(v > 0.0)), int(np.sum(v < 0.0))
        n = positive + negative
        if n < 2:
            continue
        runs += 1 + int(np.sum(np.sign(v[1:]) != np.sign(v[:-1])))
        mean += 1.0 + 2.0 * positive * negative / n
        variance += (2.0 * positive * negative * (2.0 * positive * negative - n)) / (
            n * n * (n - 1.0)
        )
    if variance <= 0.0:
        return runs, mean, float("nan")
    z = (runs - mean) / math.sqrt(variance)
    return runs, mean, float(2.0 * stats.norm.sf(abs(z)))


def binned_means(
    residuals: FloatArray, slip_ratio: FloatArray, bins: int, autocorrelation_time: float
) -> BinnedResiduals:
    """Residual means in ``bins`` equal-count bins of λ (module docstring)."""
    r = np.asarray(residuals, dtype=float)
    lam = np.asarray(slip_ratio, dtype=float)
    edges = np.unique(np.quantile(lam, np.linspace(0.0, 1.0, bins + 1)))
    index = np.clip(np.searchsorted(edges, lam, side="right") - 1, 0, max(0, edges.size - 2))
    centres, means, errors, counts = [], [], [], []
    for b in range(max(0, edges.size - 1)):
        members = index == b
        n = int(np.count_nonzero(members))
        if n < 3:
            continue
        values = r[members]
        centres.append(float(lam[members].mean()))
        means.append(float(values.mean()))
        errors.append(float(values.std(ddof=1) * math.sqrt(autocorrelation_time / n)))
        counts.append(n)
    means_a, errors_a = np.array(means), np.array(errors)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(errors_a > 0.0, means_a / errors_a, 0.0)
    chi_square = float(np.sum(z * z))
    p = float(stats.chi2.sf(chi_square, z.size)) if z.size else float("nan")
    return BinnedResiduals(
        edges,
        np.array(centres),
        means_a,
        errors_a,
        np.array(counts, dtype=np.int64),
        z,
        chi_square,
        p,
    )


def diagnose(
    residuals: Sequence[FloatArray],
    slip_ratios: Sequence[FloatArray],
    *,
    bins: int = 10,
    ljung_box_lags: int = 10,
) -> ResidualDiagnostics:
    """The tests of the module docstring on residuals given per segment (run), in time order.

    Args:
        residuals: one array per segment, in time order.
        slip_ratios: λ at each residual, same shapes.
        bins: slip-ratio bins of the binned-means test.
        ljung_box_lags: lags of the Ljung–Box statistic.
    """
    parts = [np.asarray(r, dtype=float) for r in residuals]
    ratios = [np.asarray(x, dtype=float) for x in slip_ratios]
    if len(parts) != len(ratios) or any(
        p.shape != x.shape for p, x in zip(parts, ratios, strict=True)
    ):
        raise ValueError("every residual needs its slip ratio (same shapes per segment)")
    pooled = np.concatenate(parts) if parts else np.zeros(0)
    if pooled.size < 4:
        raise ValueError(f"residual diagnostics need at least 4 residuals, got {pooled.size}")
    tau = integrated_autocorrelation(pooled, [p.size for p in parts])
    binned = binned_means(pooled, np.concatenate(ratios), bins, tau)
    runs, expected, runs_p = runs_test(
        [p[np.argsort(x, kind="stable")] for p, x in zip(parts, ratios, strict=True)]
    )
    centred = [p - p.mean() for p in parts if p.size > 2]
    total = sum(float(c @ c) for c in centred)
    m = sum(c.size for c in centred)
    q = 0.0
    rho1 = float("nan")
    for lag in range(1, ljung_box_lags + 1):
        pairs = sum(max(0, c.size - lag) for c in centred)
        if pairs == 0 or total <= 0.0:
            break
        rho = sum(float(c[:-lag] @ c[lag:]) for c in centred if c.size > lag) / total
        if lag == 1:
            rho1 = rho
        q += rho * rho / max(1, m - lag)
    q *= m * (m + 2.0)
    lag1_p = (
        float(2.0 * stats.norm.sf(abs(rho1) * math.sqrt(m)))
        if math.isfinite(rho1)
        else float("nan")
    )
    return ResidualDiagnostics(
        count=int(pooled.size),
        rms=float(np.sqrt(np.mean(pooled * pooled))),
        binned=binned,
        runs=runs,
        expected_runs=expected,
        runs_p_value=runs_p,
        lag1_autocorrelation=rho1,
        lag1_p_value=lag1_p,
        ljung_box=float(q),
        ljung_box_p_value=float(stats.chi2.sf(q, ljung_box_lags)),
        autocorrelation_time=tau,
    )
