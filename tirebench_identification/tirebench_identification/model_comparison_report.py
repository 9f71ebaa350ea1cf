"""The model-comparison report: report.md, figures and one fitted parameter file per model."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from .model_comparison import ComparedModel, ModelComparison
from .parameter_set_writer import write_parameter_file
from .plots import plot_friction_curves, plot_residuals_vs_slip, plot_time_series
from .quasi_static import quasi_static_points


def _fit_header(comparison: ModelComparison, model: str) -> str:
    item = comparison.model(model)
    assert item.fit is not None
    runs = ", ".join(o.run.name for o in comparison.training)
    lines = [
        f"Fitted by tirebench compare: {model}, {item.fit.kind} fit to {runs}.",
        f"Validation RMS on held-out runs: {item.rms:.4g} in mu.",
        "",
    ]
    lines += item.fit.report().splitlines()
    return "\n".join(lines)


def write_comparison_report(comparison: ModelComparison, directory: str | Path) -> Path:
    """Write ``report.md`` (and its figures and parameter files) into ``directory``; returns the
    report's path."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    fitted = [m for m in comparison.models if m.fit is not None]
    lines = [
        *_introduction(comparison),
        *_verdict(comparison),
        *_quasi_static_figure(comparison, fitted, out),
        *_holdout_figures(comparison, fitted, out),
        *_fits(comparison, out),
    ]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _introduction(comparison: ModelComparison) -> list[str]:
    """The hypothesis, the bench, the runs and where they come from."""
    bench = comparison.bench
    lines = [
        "# Friction model comparison",
        "",
        "The thesis's hypothesis: *a good description of tire–road friction does not need a "
        "complex dynamic "
        "model.* Every model was fitted on the training runs and replayed along the held-out runs "
        "(docs/identification.md describes the procedure and the rules below).",
        "",
        f"- bench geometry: parameter set `{bench.name}` (R1 = {bench.tire_radius:g} m, R2 = "
        f"{bench.roller_radius:g} m, F_n = {bench.normal_load:g} N)",
        "- training runs: "
        + ", ".join(f"`{o.run.name}` ({o.method} μ)" for o in comparison.training),
        "- held-out runs: "
        + ", ".join(f"`{o.run.name}` ({o.method} μ)" for o in comparison.holdout),
        f"- measurement noise of the held-out μ (median): {comparison.noise:.4g}",
        "",
    ]
    sources = {o.run.notes.get("bench", "") for o in (*comparison.training, *comparison.holdout)}
    if "simulated" in sources:
        lines += [
            "**These runs come from the simulated bench** (notes: bench = simulated): the numbers "
            "describe the "
            "simulation's friction model, not a real tire.",
            "",
        ]
    if (motor_note := bench.motor_note()) is not None:
        lines += [f"Note: {motor_note}. The friction comparison does not depend on it.", ""]
    return lines


def _verdict(comparison: ModelComparison) -> list[str]:
    return [
        "## Verdict",
        "",
        comparison.verdict,
        "",
        "## Verdict table",
        "",
        comparison.table(),
        "",
        "Adequate: validation RMS within 25 % of the best model's (per column). Validation "
        "residuals: "
        "`structured` when a residual test rejects noise at p < 10⁻³ (residual_diagnostics).",
        "",
    ]


def _quasi_static_figure(
    comparison: ModelComparison, fitted: list[ComparedModel], out: Path
) -> list[str]:
    try:
        points = quasi_static_points(comparison.training)
        figure = plot_friction_curves(
            points,
            [m.fit for m in fitted if m.fit is not None],
            comparison.bench,
            out / "friction_curves.png",
        )
    except ValueError as error:
        return ["## Quasi-static curves", "", f"(no figure: {error})", ""]
    return [
        "## Quasi-static curves",
        "",
        f"![quasi-static points and fitted curves]({figure.name})",
        "",
    ]


def _holdout_figures(
    comparison: ModelComparison, fitted: list[ComparedModel], out: Path
) -> list[str]:
    """Each held-out run with every model's prediction, and the validation residuals vs λ."""
    lines = ["## Held-out runs", ""]
    for k, observation in enumerate(comparison.holdout):
        predictions = {m.model: m.evaluations[k].predicted for m in fitted}
        name = f"holdout_{k}_{observation.run.name}.png"
        plot_time_series(
            observation.times,
            observation.values,
            predictions,
            ~observation.quasi_static,
            out / name,
            f"held-out run {observation.run.name}",
        )
        lines += [f"![{observation.run.name}]({name})", ""]
    residuals = {m.model: np.concatenate([e.error for e in m.evaluations]) for m in fitted}
    ratios = {
        m.model: np.concatenate([e.observation.slip_ratio for e in m.evaluations]) for m in fitted
    }
    if residuals:
        plot_residuals_vs_slip(
            ratios, residuals, out / "validation_residuals.png", "validation residuals vs λ"
        )
        lines += ["![validation residuals vs slip ratio](validation_residuals.png)", ""]
    return lines


def _fits(comparison: ModelComparison, out: Path) -> list[str]:
    """Every model's fit report, validation diagnostics and fitted parameter file."""
    bench = comparison.bench
    lines = ["## Fits", ""]
    for m in comparison.models:
        if m.fit is None:
            lines += [f"### {m.model}", "", f"fit failed: {m.error}", ""]
            continue
        fitted_bench = dataclasses.replace(
            bench, name=f"{bench.name}_{m.model}_fitted", friction=m.fit.friction
        )
        file = write_parameter_file(
            fitted_bench, out / f"fitted_{m.model}.yaml", _fit_header(comparison, m.model)
        )
        diagnostics = m.diagnostics.describe() if m.diagnostics is not None else ""
        lines += [
            f"### {m.model}",
            "",
            "```",
            m.fit.report(),
            "```",
            "",
            f"validation: {diagnostics}",
            "",
            f"parameter file: [{file.name}]({file.name})",
            "",
        ]
    return lines
