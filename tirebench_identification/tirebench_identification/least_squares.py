"""Bounded nonlinear least squares with parameter uncertainties.

The fits minimise Σ r_i(x)² (``scipy.optimize.least_squares``, trust-region
reflective within box bounds) over residuals r_i that are already divided by
each point's noise scale.  Uncertainties come from the linearisation at the
optimum:

    Cov(x̂) = s²·(JᵀJ)⁻¹·τ,   s² = Σ r_i² / (m − p),

J the residuals' Jacobian at x̂ (m residuals, p free parameters).  Scaling
by the residual variance s² makes the covariance honest when the noise
scales were only known up to a factor — and when the model does not fit, in
which case s² is large and so are the uncertainties.  τ ≥ 1 is the
integrated autocorrelation time of the residuals (in residual spacings),
1 + 2·Σ_k ρ_k summed over lags while the autocorrelation stays positive
(Geyer's initial positive sequence), pooled over the independent segments
(runs) of the residual vector: correlated residuals carry less information
than their number suggests, and τ says how much less.

The pseudo-inverse of JᵀJ drops directions the data do not determine
(singular values below 1e-10 of the largest); the parameters involved get a
standard error of NaN and are listed as not identifiable.  A parameter that
ends on a bound is reported as such: its linearised standard error is not a
confidence interval.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

FloatArray = NDArray[np.float64]

#: Relative singular value below which a direction of JᵀJ counts as undetermined.
RANK_TOLERANCE = 1e-10


def integrated_autocorrelation(
    residuals: FloatArray, segments: Sequence[int] | None = None, max_lag: int | None = None
) -> float:
    """τ = 1 + 2·Σ ρ_k over the initial positive sequence of the pooled autocorrelation (module
    docstring).

    Args:
        residuals: the residual vector.
        segments: lengths of consecutive independent segments (default: one).
        max_lag: largest lag considered (default: a tenth of the shortest segment, at least 1).
    """
    r = np.asarray(residuals, dtype=float)
    lengths = [r.size] if segments is None else [int(n) for n in segments]
    if sum(lengths) != r.size:
        raise ValueError(
            f"segment lengths sum to {sum(lengths)}, the residual vector has {r.size} values"
        )
    parts = []
    start = 0
    for length in lengths:
        part = r[start : start + length]
        start += length
        if part.size >= 2:
            parts.append(part - part.mean())
    if not parts:
        return 1.0
    total = sum(float(p @ p) for p in parts)
    if total <= 0.0:
        return 1.0
    shortest = min(p.size for p in parts)
    limit = max(1, shortest // 10) if max_lag is None else max(1, min(max_lag, shortest - 1))
    tau = 1.0
    for lag in range(1, limit + 1):
        rho = sum(float(p[:-lag] @ p[lag:]) for p in parts if p.size > lag) / total
        if rho <= 0.0:
            break
        tau += 2.0 * rho
    return tau


@dataclass(frozen=True)
class LeastSquaresResult:
    """The optimum and its linearised uncertainty (module docstring).

    Attributes:
        x: the estimate x̂.
        covariance: Cov(x̂), scaled by s² and τ (NaN rows for undetermined directions).
        residuals: r(x̂).
        residual_variance: s² = Σr²/(m − p).
        autocorrelation_time: τ.
        dof: m − p.
        at_lower, at_upper: which parameters ended on a bound.
        undetermined: which parameters lie in a direction the data do not determine.
        success, message, evaluations: the optimiser's report.
    """

    x: FloatArray
    covariance: FloatArray
    residuals: FloatArray
    residual_variance: float
    autocorrelation_time: float
    dof: int
    at_lower: NDArray[np.bool_]
    at_upper: NDArray[np.bool_]
    undetermined: NDArray[np.bool_]
    success: bool
    message: str
    evaluations: int
    jacobian: FloatArray = field(repr=False, default_factory=lambda: np.zeros((0, 0)))

    @property
    def standard_errors(self) -> FloatArray:
        variance = np.diag(self.covariance)
        with np.errstate(invalid="ignore"):
            return np.where(variance >= 0.0, np.sqrt(np.abs(variance)), np.nan)

    @property
    def correlation(self) -> FloatArray:
        se = self.standard_errors
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.covariance / np.outer(se, se)


def covariance_from_jacobian(
    jacobian: FloatArray, residual_variance: float, inflation: float = 1.0
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """s²·τ·(JᵀJ)⁺ and the parameters touched by undetermined directions."""
    j = np.asarray(jacobian, dtype=float)
    p = j.shape[1]
    if j.size == 0:
        return np.full((p, p), np.nan), np.ones(p, dtype=bool)
    _, singular, vt = np.linalg.svd(j, full_matrices=False)
    keep = singular > RANK_TOLERANCE * (singular[0] if singular.size else 0.0)
    inverse = (vt[keep].T / singular[keep] ** 2) @ vt[keep]
    undetermined = np.zeros(p, dtype=bool)
    if not np.all(keep):
        null = vt[~keep]
        undetermined = np.any(np.abs(null) > 1e-3, axis=0)
    covariance = residual_variance * inflation * inverse
    covariance[undetermined, :] = np.nan
    covariance[:, undetermined] = np.nan
    return covariance, undetermined


def fit_least_squares(
    residual: Callable[[FloatArray], FloatArray],
    start: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    *,
    segments: Sequence[int] | None = None,
    max_evaluations: int = 60,
    relative_step: float = 1e-6,
) -> LeastSquaresResult:
    """Minimise Σ residual(x)² within [lower, upper]; uncertainties as in the module docstring.

    Args:
        residual: x → noise-scaled residual vector (fixed length).
        start: x₀ (inside the bounds).
        lower, upper: the box.
        segments: lengths of the independent segments of the residual vector
            (for τ; default: one segment).
        max_evaluations: limit on residual evaluations (the Jacobian's included).
        relative_step: finite-difference step for the Jacobian, relative to x.
    """
    x0 = np.asarray(start, dtype=float)
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    result = least_squares(
        residual,
        x0,
        bounds=(lo, hi),
        method="trf",
        x_scale="jac",
        diff_step=np.full(x0.size, relative_step),  # the same step for every parameter
        max_nfev=max_evaluations,
        xtol=1e-8,
        ftol=1e-8,
        gtol=1e-8,
    )
    r = np.asarray(result.fun, dtype=float)
    m, p = r.size, x0.size
    dof = m - p
    variance = float(r @ r) / dof if dof > 0 else float("nan")
    tau = integrated_autocorrelation(r, segments)
    span = hi - lo
    at_lower = result.x <= lo + 1e-7 * np.where(np.isfinite(span), span, 1.0)
    at_upper = result.x >= hi - 1e-7 * np.where(np.isfinite(span), span, 1.0)
    # The free parameters' Jacobian; the active-bound ones are held (their linear error is not a
    # confidence interval).
    free = ~(at_lower | at_upper)
    covariance = np.full((p, p), np.nan)
    undetermined = np.zeros(p, dtype=bool)
    if np.any(free) and dof > 0:
        sub, sub_undetermined = covariance_from_jacobian(
            np.asarray(result.jac)[:, free],
            variance,
            max(1.0, tau),  # dense: finite differences
        )
        covariance[np.ix_(free, free)] = sub
        undetermined[free] = sub_undetermined
    return LeastSquaresResult(
        x=result.x.copy(),
        covariance=covariance,
        residuals=r,
        residual_variance=variance,
        autocorrelation_time=tau,
        dof=dof,
        at_lower=at_lower,
        at_upper=at_upper,
        undetermined=undetermined,
        success=bool(result.success),
        message=str(result.message),
        evaluations=int(result.nfev),
        jacobian=np.asarray(result.jac, dtype=float),
    )
