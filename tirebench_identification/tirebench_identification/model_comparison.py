"""Model comparison: every model fitted on some runs and validated on others — the thesis's
question in numbers.

The thesis's hypothesis: a good description of tire–road friction does not
need a complex dynamic model.  :func:`compare_models` puts it to the data:

1. every model is fitted on the *training* runs (:func:`.friction_fit.fit_friction`:
   static maps to the quasi-static points, dynamic models to the time series),
2. each fitted model is replayed along the *held-out* runs
   (:func:`.friction_fit.evaluate_model`) — a static map is evaluated at each
   sample's (s, ω2), as a controller would use it —
3. and the validation errors are tabulated: RMS over all points, over
   transient points (slip steps and reversals, :mod:`.friction_observation`)
   and over the rest, the largest transient error, the parameter count, and
   the validation residuals' structure (:mod:`.residual_diagnostics`).

Verdict (the rules, so that a reader can check them):

- a model is *adequate* where its validation RMS is within 25 % of the best
  model's, or where its error beyond the best's, √(RMS² − RMS_best²), is within
  the noise floor: the measured noise of the held-out runs, never below
  :data:`MU_RESOLUTION` = 0.001 (all points, quasi-static points, dynamic
  points separately).  So RMS 0.0004 against a best of 0.0000 on noise-free
  data is adequate (a difference no bench could measure), and a static map
  whose transient error exceeds the best dynamic model's by more than the
  noise is not;
- the hypothesis is **supported** when the best static map is adequate on all
  points and on the dynamic points; **supported for quasi-static use only**
  when it is adequate on the quasi-static points but not on the dynamic ones;
  **not supported** otherwise.

The measurement noise is part of the report (the median noise level of the
held-out runs): differences well below it are not differences.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from tirebench_model.friction import make_friction_model
from tirebench_model.friction import registry as friction_registry
from tirebench_model.parameters import BenchParameters, FrictionParameters

from .friction_fit import FrictionFit, ModelEvaluation, evaluate_model, fit_friction
from .friction_observation import FrictionObservation, ObservationError, noise_level
from .model_parameters import default_start
from .residual_diagnostics import ResidualDiagnostics, diagnose

ADEQUACY_MARGIN = 1.25
#: [-] The smallest μ error that counts as a difference between models when the data show
#: less noise (noise-free simulations): half the 0.002 RMS of the finest μ measurement the
#: sensor chain models (a torque sensor, :mod:`.sensors`).
MU_RESOLUTION = 0.001
#: The models compared, from the friction registry (:mod:`tirebench_model.friction.registry`).
STATIC_MODELS = friction_registry.static_models()
DYNAMIC_MODELS = friction_registry.dynamic_models()
ALL_MODELS = (*DYNAMIC_MODELS, *STATIC_MODELS)


@dataclass
class ComparedModel:
    """One model's fit and validation.

    Attributes:
        model: its name.
        fit: the fit on the training runs (None if it failed; ``error`` says why).
        evaluations: one per held-out run.
        rms, quasi_static_rms, dynamic_rms: validation RMS of μ (pooled).
        dynamic_peak: largest |error| at a held-out dynamic point.
        diagnostics: the validation residuals' structure.
        error: why the fit failed, if it did.
    """

    model: str
    fit: FrictionFit | None
    evaluations: list[ModelEvaluation] = field(default_factory=list)
    rms: float = math.nan
    quasi_static_rms: float = math.nan
    dynamic_rms: float = math.nan
    dynamic_peak: float = math.nan
    diagnostics: ResidualDiagnostics | None = None
    error: str = ""

    @property
    def is_static(self) -> bool:
        return self.model in STATIC_MODELS

    @property
    def parameter_count(self) -> int:
        return self.fit.parameter_count if self.fit is not None else 0


@dataclass
class ModelComparison:
    """The comparison of :func:`compare_models` (module docstring)."""

    bench: BenchParameters
    training: tuple[FrictionObservation, ...]
    holdout: tuple[FrictionObservation, ...]
    models: list[ComparedModel]
    noise: float
    verdict: str
    adequate: dict[str, dict[str, bool]]

    def model(self, name: str) -> ComparedModel:
        for item in self.models:
            if item.model == name:
                return item
        raise KeyError(name)

    def table(self) -> str:
        """The verdict table (Markdown)."""
        header = (
            "| model | kind | parameters | training RMS | validation RMS | quasi-static RMS | "
            "dynamic RMS | "
            "peak dynamic error | validation residuals | adequate (all / quasi-static / dynamic) |"
        )
        lines = [header, "|" + "---|" * 10]
        for m in self.models:
            if m.fit is None:
                lines.append(f"| {m.model} | — | — | fit failed: {m.error} | | | | | | |")
                continue
            flags = self.adequate[m.model]
            structure = (
                "structured"
                if m.diagnostics is not None and m.diagnostics.structured
                else "noise-like"
            )
            lines.append(
                f"| {m.model} | {'static map' if m.is_static else 'dynamic'} ({m.fit.kind} fit) | "
                f"{m.parameter_count} | "
                f"{m.fit.rms:.4f} | {m.rms:.4f} | {_fmt(m.quasi_static_rms)} | "
                f"{_fmt(m.dynamic_rms)} | "
                f"{_fmt(m.dynamic_peak)} | {structure} | "
                + " / ".join(
                    "yes" if flags[k] else "no" for k in ("all", "quasi_static", "dynamic")
                )
                + " |"
            )
        return "\n".join(lines)


def _fmt(value: float) -> str:
    return f"{value:.4f}" if math.isfinite(value) else "—"


def _pooled_rms(parts: Sequence[np.ndarray]) -> float:
    values = np.concatenate([np.asarray(p, dtype=float) for p in parts]) if parts else np.zeros(0)
    return float(np.sqrt(np.mean(values * values))) if values.size else math.nan


def _adequacy(models: Sequence[ComparedModel], noise: float) -> dict[str, dict[str, bool]]:
    fitted = [m for m in models if m.fit is not None]
    out: dict[str, dict[str, bool]] = {}
    best = {
        key: min(
            (getattr(m, attr) for m in fitted if math.isfinite(getattr(m, attr))), default=math.nan
        )
        for key, attr in (
            ("all", "rms"),
            ("quasi_static", "quasi_static_rms"),
            ("dynamic", "dynamic_rms"),
        )
    }
    for m in fitted:
        out[m.model] = {}
        for key, attr in (
            ("all", "rms"),
            ("quasi_static", "quasi_static_rms"),
            ("dynamic", "dynamic_rms"),
        ):
            value = getattr(m, attr)
            out[m.model][key] = not math.isfinite(best[key]) or bool(
                math.isfinite(value) and is_adequate(value, best[key], noise)
            )
    return out


def noise_floor(noise: float) -> float:
    """The μ error below which two models cannot be told apart: the measured noise, never
    below :data:`MU_RESOLUTION` (noise-free simulated data measure a noise of 0)."""
    return max(noise, MU_RESOLUTION) if math.isfinite(noise) else MU_RESOLUTION


def excess_rms(rms: float, best: float) -> float:
    """A model's error beyond the best model's, in quadrature: √(rms² − best²) (the part of
    its validation error that the best model does not have, if the two are independent)."""
    return math.sqrt(max(rms * rms - best * best, 0.0))


def is_adequate(rms: float, best: float, noise: float) -> bool:
    """Adequate: within :data:`ADEQUACY_MARGIN` of the best RMS, or its excess error over the
    best (:func:`excess_rms`) within the noise floor (:func:`noise_floor`)."""
    return rms <= ADEQUACY_MARGIN * best or excess_rms(rms, best) <= noise_floor(noise)


def _verdict(
    models: Sequence[ComparedModel], adequate: dict[str, dict[str, bool]], noise: float
) -> str:
    statics = [m for m in models if m.is_static and m.fit is not None]
    dynamics = [m for m in models if not m.is_static and m.fit is not None]
    if not statics or not dynamics:
        return (
            "not decided: the comparison needs at least one static map and one dynamic model fitted"
        )
    best_static = min(statics, key=lambda m: m.rms)
    best_dynamic = min(dynamics, key=lambda m: m.rms)
    flags = adequate[best_static.model]
    numbers = (
        f"best static map {best_static.model} ({best_static.parameter_count} parameters): "
        "validation RMS "
        f"{best_static.rms:.4f}, quasi-static {_fmt(best_static.quasi_static_rms)}, dynamic "
        f"{_fmt(best_static.dynamic_rms)}; best dynamic model {best_dynamic.model} "
        f"({best_dynamic.parameter_count} parameters): {best_dynamic.rms:.4f}, quasi-static "
        f"{_fmt(best_dynamic.quasi_static_rms)}, dynamic {_fmt(best_dynamic.dynamic_rms)}; "
        f"measurement noise ≈ {noise:.4f}; adequate = RMS within 25 % of the best, or "
        f"√(RMS² − best²) ≤ the noise floor {noise_floor(noise):.4f}"
    )
    if flags["all"] and flags["dynamic"]:
        answer = "SUPPORTED: a static map describes these runs as well as any dynamic model"
    elif flags["quasi_static"]:
        answer = (
            "SUPPORTED FOR QUASI-STATIC USE ONLY: a static map matches the quasi-static friction, "
            "but in slip transients and fast sweeps a dynamic model is clearly better"
        )
    else:
        answer = (
            "NOT SUPPORTED: no static map comes within 25 % or within the noise floor "
            f"({noise_floor(noise):.4f}) of the best dynamic model"
        )
    return f"{answer} ({numbers})"


def compare_models(
    training: Sequence[FrictionObservation],
    holdout: Sequence[FrictionObservation],
    bench: BenchParameters,
    models: Sequence[str] = ALL_MODELS,
    starts: dict[str, FrictionParameters] | None = None,
) -> ModelComparison:
    """Fit every model on ``training``, validate on ``holdout`` (module docstring).

    Args:
        training, holdout: observed runs; no run may be in both.
        bench: the geometry the models are bound to (and the start values' source).
        models: the models to compare.
        starts: start values per model (default :func:`.model_parameters.default_start`).

    Raises:
        ValueError: a run is in both sets, or a set is empty.
    """
    if not training or not holdout:
        raise ValueError("the comparison needs training runs and held-out runs")
    shared = {(o.run.source, o.run.name) for o in training} & {
        (o.run.source, o.run.name) for o in holdout
    }
    if shared:
        raise ValueError(
            "runs used for both fitting and validation: "
            + ", ".join(name for _, name in sorted(shared))
        )
    compared: list[ComparedModel] = []
    for model in models:
        start = (starts or {}).get(model) or default_start(model, bench.friction)
        try:
            fit = fit_friction(training, bench, start)
        except (ValueError, RuntimeError) as error:
            compared.append(ComparedModel(model, None, error=str(error)))
            continue
        fitted = make_friction_model(bench, fit.friction)
        evaluations = [evaluate_model(fitted, o) for o in holdout]
        dynamic = [e.error[~e.observation.quasi_static] for e in evaluations]
        quiet = [e.error[e.observation.quasi_static] for e in evaluations]
        peaks = [e.dynamic_peak for e in evaluations if math.isfinite(e.dynamic_peak)]
        compared.append(
            ComparedModel(
                model=model,
                fit=fit,
                evaluations=evaluations,
                rms=_pooled_rms([e.error for e in evaluations]),
                quasi_static_rms=_pooled_rms(quiet),
                dynamic_rms=_pooled_rms(dynamic),
                dynamic_peak=max(peaks) if peaks else math.nan,
                diagnostics=diagnose(
                    [e.error for e in evaluations], [e.observation.slip_ratio for e in evaluations]
                ),
            )
        )
    levels = []
    for o in holdout:
        try:
            levels.append(noise_level(o))
        except ObservationError:
            pass
    noise = float(np.median(levels)) if levels else math.nan
    adequate = _adequacy(compared, noise)
    return ModelComparison(
        bench,
        tuple(training),
        tuple(holdout),
        compared,
        noise,
        _verdict(compared, adequate, noise),
        adequate,
    )
