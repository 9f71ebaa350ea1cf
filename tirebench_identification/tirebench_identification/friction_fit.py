"""Fitting the friction models of docs/model.md §3 to recorded runs.

Two kinds of fit (:mod:`.model_parameters` says which parameters each adjusts):

``static`` — to quasi-static μ–λ points (:mod:`.quasi_static`)
    The model's steady state at every sample (:func:`.friction_replay.steady_friction`:
    the map of a static model, the steady state of a dynamic one) is
    observed and binned exactly like the data; the residual of each point is
    divided by its noise standard error.  The assumption: away from
    transients and averaged over both sweep directions, the measured μ is the
    quasi-static one.

``dynamic`` — to the time series
    The model is replayed along each run's recorded s(t) and ω1(t)
    (:func:`.friction_replay.replay_friction`), its μ(t) observed like the
    data (:mod:`.friction_observation`), and compared at the fit points of
    every run (transients included); each run's residuals are divided by that
    run's measurement noise level (:func:`.friction_observation.noise_level`).
    The assumptions: the recorded s and ω1 are the contact's motion (their
    noise is small next to the slips that matter), and the friction state is
    at its steady state at the start of each run.

Both minimise the sum of squared scaled residuals with scipy's bounded least
squares (:mod:`.least_squares`), which also gives the covariance of the
estimate (Jacobian at the optimum, scaled by the residual variance and the
residuals' autocorrelation time).  Every fit reports the residual
diagnostics of :mod:`.residual_diagnostics` and, for static fits, the
lack-of-fit test: Σ(scaled residual)² against χ²(m − p) — a model that
cannot describe the quasi-static curve leaves a ratio far above 1, which is
reported, not hidden.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from tirebench_model.friction import FrictionModel, make_friction_model
from tirebench_model.parameters import BenchParameters, FrictionParameters, ParameterError

from .friction_observation import FrictionObservation, noise_level
from .friction_replay import replay_friction, steady_friction
from .least_squares import LeastSquaresResult, fit_least_squares
from .model_parameters import QUANTITIES, Parameterization
from .quasi_static import NOISE_FLOOR, QuasiStaticPoints, quasi_static_points
from .residual_diagnostics import ResidualDiagnostics, diagnose

FloatArray = NDArray[np.float64]

# : Largest μ error of :func:`.friction_replay.replay_friction` against the plant's own integration
# on the
#: shipped procedures (tests/tirebench_identification/test_replay_numerics.py): 2·10⁻⁵; with margin.
REPLAY_ACCURACY = 5e-5


@dataclass(frozen=True)
class ParameterEstimate:
    """One fitted (or derived) quantity.

    Attributes:
        name: the parameter-file key (``static_excess`` for μ_s − μ_c).
        symbol, unit: as in docs/model.md.
        value: the estimate.
        standard_error: its linearised standard error (NaN if not available).
        status: "" (free, inside its bounds), "at lower bound", "at upper
            bound", "not identifiable" or "derived".
    """

    name: str
    symbol: str
    unit: str
    value: float
    standard_error: float
    status: str = ""

    def describe(self) -> str:
        error = f" ± {self.standard_error:.3g}" if math.isfinite(self.standard_error) else ""
        unit = f" {self.unit}" if self.unit else ""
        status = f"  [{self.status}]" if self.status else ""
        relative = (
            f" ({100 * self.standard_error / abs(self.value):.2g} %)"
            if math.isfinite(self.standard_error) and self.value
            else ""
        )
        return f"{self.symbol:>10} = {self.value:.6g}{error}{unit}{relative}{status}"


@dataclass
class FrictionFit:
    """The result of one fit (module docstring).

    Attributes:
        model: the friction model's name.
        kind: ``static`` or ``dynamic``.
        friction: the fitted parameters (complete, validated).
        parameterization: what was free.
        estimates: the free (and derived) quantities with their standard errors.
        solution: the least-squares result (covariance, residual variance, τ).
        observations: the runs fitted.
        points: the quasi-static points (static fits).
        rms: RMS of the residuals in μ at the fit points.
        diagnostics: residual diagnostics of the fit.
        lack_of_fit_ratio, lack_of_fit_p_value: Σ(scaled residual)²/(m − p)
            and its χ² tail probability (static fits; NaN for dynamic ones,
            whose noise scale is estimated, not known).
        notes: remarks that belong with the numbers.
    """

    model: str
    kind: str
    friction: FrictionParameters
    parameterization: Parameterization
    estimates: list[ParameterEstimate]
    solution: LeastSquaresResult
    observations: tuple[FrictionObservation, ...]
    points: QuasiStaticPoints | None
    rms: float
    diagnostics: ResidualDiagnostics
    lack_of_fit_ratio: float = math.nan
    lack_of_fit_p_value: float = math.nan
    notes: list[str] = field(default_factory=list)

    @property
    def parameter_count(self) -> int:
        return len(self.parameterization.free)

    def estimate(self, name: str) -> ParameterEstimate:
        for item in self.estimates:
            if item.name == name:
                return item
        raise KeyError(
            f"{name!r} was not fitted; fitted: {', '.join(e.name for e in self.estimates)}"
        )

    def report(self) -> str:
        data = (
            f"{len(self.points)} quasi-static points"
            if self.points is not None
            else f"{sum(len(o) for o in self.observations)} points of {len(self.observations)} "
            "time series"
        )
        lines = [
            f"{self.model} ({self.kind} fit to {data} from "
            f"{', '.join(o.run.name for o in self.observations)}; μ observed: "
            f"{', '.join(sorted({o.method for o in self.observations}))})"
        ]
        lines += ["  " + e.describe() for e in self.estimates]
        correlation = self.solution.correlation
        names = self.parameterization.symbols()
        strong = [
            f"{names[i]}–{names[j]} {correlation[i, j]:+.3f}"
            for i in range(len(names))
            for j in range(i + 1, len(names))
            if math.isfinite(correlation[i, j]) and abs(correlation[i, j]) > 0.9
        ]
        if strong:
            lines.append("  strongly correlated estimates (|r| > 0.9): " + ", ".join(strong))
        lines.append(
            f"  RMS residual {self.rms:.4g} in μ; residual variance s² = "
            f"{self.solution.residual_variance:.3g} "
            "(of the scaled residuals), autocorrelation time τ = "
            f"{self.solution.autocorrelation_time:.2f}"
        )
        if math.isfinite(self.lack_of_fit_ratio):
            lines.append(
                f"  lack of fit: χ²/(m − p) = {self.lack_of_fit_ratio:.3g} "
                f"(p = {self.lack_of_fit_p_value:.2g}; ≈ 1 when the model describes the points "
                "within their noise)"
            )
        lines.append("  " + self.diagnostics.describe())
        if self.rms < REPLAY_ACCURACY:
            lines.append(
                "  (the residuals are below the replay's numerical accuracy, ≈ "
                f"{REPLAY_ACCURACY:g} in μ: "
                "their structure is the integration's, not the model's)"
            )
        lines += ["  note: " + note for note in self.notes]
        return "\n".join(lines)


def _estimates(
    parameterization: Parameterization, solution: LeastSquaresResult
) -> list[ParameterEstimate]:
    errors = solution.standard_errors
    out = []
    for k, name in enumerate(parameterization.free):
        info = QUANTITIES[name]
        status = (
            "at lower bound"
            if solution.at_lower[k]
            else "at upper bound"
            if solution.at_upper[k]
            else "not identifiable"
            if solution.undetermined[k]
            else ""
        )
        out.append(
            ParameterEstimate(
                name, info.symbol, info.unit, float(solution.x[k]), float(errors[k]), status
            )
        )
    for name, symbol, value, error in parameterization.derived(solution.x, solution.covariance):
        unit = QUANTITIES[name].unit if name in QUANTITIES else ""
        out.append(ParameterEstimate(name, symbol, unit, value, error, "derived"))
    return out


def _model(
    bench: BenchParameters, parameterization: Parameterization, x: FloatArray
) -> FrictionModel | None:
    try:
        return make_friction_model(bench, parameterization.friction(x))
    except ParameterError:
        return None


def _fit_notes(parameterization: Parameterization, bench: BenchParameters) -> list[str]:
    notes = []
    base = parameterization.base.values
    fixed = [
        name
        for name in (
            "viscous_friction",
            "stribeck_exponent",
            "patch_length",
            "rolling_coefficient",
            "bristle_damping",
            "bristle_stiffness",
        )
        if hasattr(base, name) and name not in parameterization.free
    ]
    if fixed and parameterization.model.startswith("lugre"):
        notes.append(
            "held at their start values: "
            + ", ".join(f"{QUANTITIES[n].symbol} = {getattr(base, n):g}" for n in fixed)
        )
    if (motor_note := bench.motor_note()) is not None:
        notes.append(motor_note)
    return notes


def fit_static(
    observations: Sequence[FrictionObservation],
    bench: BenchParameters,
    start: FrictionParameters,
    *,
    free: Sequence[str] | None = None,
    bin_width: float | None = None,
) -> FrictionFit:
    """Fit ``start.model`` to the quasi-static points of the observed runs (module docstring).

    Args:
        observations: the observed runs (slow sweeps; transients are left out).
        bench: the bench geometry (R1, R2, λ_max) the model is bound to.
        start: the model and its start values (and the values of fixed parameters).
        free: the free quantities (default: :data:`.model_parameters.DEFAULT_FREE`).
        bin_width: λ-bin width of the points (default :data:`.quasi_static.DEFAULT_BIN_WIDTH`).
    """
    parameterization = Parameterization.create(start, "static", free)
    points = (
        quasi_static_points(observations)
        if bin_width is None
        else quasi_static_points(observations, bin_width=bin_width)
    )
    scale = np.sqrt(points.variance)
    motions = [o.run.motion() for o in observations]
    penalty = np.full(len(points), 1e6)

    def model_points(model: FrictionModel) -> FloatArray:
        return points.model_points(
            [
                o.observe_series(steady_friction(model, m))
                for o, m in zip(observations, motions, strict=True)
            ]
        )

    def residual(x: FloatArray) -> FloatArray:
        model = _model(bench, parameterization, x)
        if model is None:
            return penalty
        return (model_points(model) - points.friction) / scale

    solution = fit_least_squares(
        residual,
        parameterization.start(),
        *parameterization.bounds(),
        segments=[int(np.count_nonzero(points.run_index == k)) for k in range(len(observations))],
    )
    friction = parameterization.friction(solution.x)
    fitted = make_friction_model(bench, friction)
    error = model_points(fitted) - points.friction
    dof = max(1, len(points) - len(parameterization.free))
    chi_square = float(np.sum((error / scale) ** 2))
    by_run = [np.flatnonzero(points.run_index == k) for k in range(len(observations))]
    by_run = [idx for idx in by_run if idx.size]
    diagnostics = diagnose(
        [error[idx] for idx in by_run],
        [points.slip_ratio[idx] for idx in by_run],
        bins=min(10, max(2, len(points) // 5)),
    )
    notes = _fit_notes(parameterization, bench)
    one_sided = int(np.count_nonzero(~points.two_sided))
    if one_sided:
        notes.append(
            f"{one_sided} of {len(points)} points come from one sweep direction only (lag not "
            "cancelled)"
        )
    return FrictionFit(
        model=start.model,
        kind="static",
        friction=friction,
        parameterization=parameterization,
        estimates=_estimates(parameterization, solution),
        solution=solution,
        observations=tuple(observations),
        points=points,
        rms=float(np.sqrt(np.mean(error * error))),
        diagnostics=diagnostics,
        lack_of_fit_ratio=chi_square / dof,
        lack_of_fit_p_value=float(stats.chi2.sf(chi_square, dof)),
        notes=notes,
    )


def fit_dynamic(
    observations: Sequence[FrictionObservation],
    bench: BenchParameters,
    start: FrictionParameters,
    *,
    free: Sequence[str] | None = None,
) -> FrictionFit:
    """Fit the dynamic model ``start.model`` to the observed time series (module docstring).

    Args:
        observations: the observed runs (sweeps, steps, reversals).
        bench: the bench geometry the model is bound to.
        start: the model and its start values (e.g. from :func:`fit_static`).
        free: the free quantities (default: :data:`.model_parameters.DEFAULT_FREE`).
    """
    parameterization = Parameterization.create(start, "dynamic", free)
    scales = [max(NOISE_FLOOR, noise_level(o)) for o in observations]
    motions = [o.run.motion() for o in observations]
    sizes = [len(o) for o in observations]
    penalty = np.full(sum(sizes), 1e6)

    def errors(model: FrictionModel) -> list[FloatArray]:
        return [
            o.observe(replay_friction(model, m)) - o.values
            for o, m in zip(observations, motions, strict=True)
        ]

    def residual(x: FloatArray) -> FloatArray:
        model = _model(bench, parameterization, x)
        if model is None:
            return penalty
        return np.concatenate([e / s for e, s in zip(errors(model), scales, strict=True)])

    solution = fit_least_squares(
        residual, parameterization.start(), *parameterization.bounds(), segments=sizes
    )
    friction = parameterization.friction(solution.x)
    error = errors(make_friction_model(bench, friction))
    pooled = np.concatenate(error)
    diagnostics = diagnose(error, [o.slip_ratio for o in observations])
    notes = _fit_notes(parameterization, bench)
    notes.append(
        "noise levels of the runs (μ RMS): "
        + ", ".join(f"{o.run.name} {s:.2g}" for o, s in zip(observations, scales, strict=True))
    )
    return FrictionFit(
        model=start.model,
        kind="dynamic",
        friction=friction,
        parameterization=parameterization,
        estimates=_estimates(parameterization, solution),
        solution=solution,
        observations=tuple(observations),
        points=None,
        rms=float(np.sqrt(np.mean(pooled * pooled))),
        diagnostics=diagnostics,
        notes=notes,
    )


def fit_friction(
    observations: Sequence[FrictionObservation],
    bench: BenchParameters,
    start: FrictionParameters,
    *,
    kind: str | None = None,
    free: Sequence[str] | None = None,
) -> FrictionFit:
    """The fit the command line runs: static maps to quasi-static points; dynamic models to the
    time series,
    starting from the given values or from a fit to the quasi-static points, whichever fits the
    series better.

    Args:
        kind: ``static`` or ``dynamic``; default ``dynamic`` for LuGre models, ``static`` for maps.
    """
    parameterization = Parameterization.create(start, kind)
    if parameterization.kind == "static":
        return fit_static(observations, bench, start, free=free)
    candidates = [start]
    try:
        candidates.append(fit_static(observations, bench, start).friction)
    except ValueError:
        pass  # no quasi-static points (steps only): start from the given values
    # The quasi-static points carry the sweeps' residual lag; start from whichever candidate the
    # time series prefer.
    initial = min(candidates, key=lambda friction: dynamic_cost(observations, bench, friction))
    return fit_dynamic(observations, bench, initial, free=free)


def dynamic_cost(
    observations: Sequence[FrictionObservation],
    bench: BenchParameters,
    friction: FrictionParameters,
) -> float:
    """Σ over runs of the mean squared error of the model's observed μ, each run divided by its
    noise level."""
    model = make_friction_model(bench, friction)
    total = 0.0
    for o in observations:
        error = o.observe(replay_friction(model, o.run.motion())) - o.values
        total += float(np.mean(error * error)) / max(NOISE_FLOOR, noise_level(o)) ** 2
    return total


@dataclass(frozen=True)
class ModelEvaluation:
    """A model's μ against one observed run (validation).

    Attributes:
        observation: the run.
        predicted: the model's observed μ at the fit points.
        error: predicted − observed.
        rms, quasi_static_rms, dynamic_rms: RMS of the error over all points, the
            quasi-static points and the others (transients, fast sweeps; NaN where
            there are none, see :mod:`.friction_observation`).
        dynamic_peak: largest |error| at a dynamic point (NaN if none).
    """

    observation: FrictionObservation
    predicted: FloatArray
    error: FloatArray
    rms: float
    quasi_static_rms: float
    dynamic_rms: float
    dynamic_peak: float


def _rms(values: FloatArray) -> float:
    return float(np.sqrt(np.mean(values * values))) if values.size else math.nan


def evaluate_model(model: FrictionModel, observation: FrictionObservation) -> ModelEvaluation:
    """Replay ``model`` along the observed run and compare (the model's steady map for static
    models)."""
    predicted = observation.observe(replay_friction(model, observation.run.motion()))
    error = predicted - observation.values
    dynamic = ~observation.quasi_static
    return ModelEvaluation(
        observation=observation,
        predicted=predicted,
        error=error,
        rms=_rms(error),
        quasi_static_rms=_rms(error[~dynamic]),
        dynamic_rms=_rms(error[dynamic]),
        dynamic_peak=float(np.max(np.abs(error[dynamic]))) if np.any(dynamic) else math.nan,
    )
