"""Figures of the fits and the model comparison (matplotlib, no display needed)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

import numpy as np

from tirebench_model.friction import make_friction_model
from tirebench_model.parameters import BenchParameters

from .friction_fit import FrictionFit
from .friction_replay import ContactMotion, steady_friction
from .quasi_static import QuasiStaticPoints


def _pyplot() -> ModuleType:
    import matplotlib  # noqa: PLC0415 — matplotlib loads only when a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415 — after the Agg backend is chosen

    return plt


def steady_curve(
    bench: BenchParameters, fit: FrictionFit, slip_ratio: np.ndarray, speed: float
) -> np.ndarray:
    """A fitted model's quasi-static μ over ``slip_ratio`` at roller surface speed ``speed``
    [m/s]."""
    model = make_friction_model(bench, fit.friction)
    lam = np.asarray(slip_ratio, dtype=float)
    slip = np.where(lam < 0.0, lam * speed / (1.0 + lam), lam * speed)
    roller = np.full(lam.shape, speed / bench.roller_radius)
    tire = (speed - slip) / bench.tire_radius
    return steady_friction(
        model, ContactMotion(np.arange(lam.size, dtype=float), slip, tire, roller)
    )


def plot_friction_curves(
    points: QuasiStaticPoints,
    fits: Sequence[FrictionFit],
    bench: BenchParameters,
    path: Path,
    title: str = "",
) -> Path:
    """The quasi-static points (with 2σ bars) and every fitted model's μ–λ curve at the points'
    median speed."""
    plt = _pyplot()
    speed = float(np.median(points.roller_speed) * bench.roller_radius)
    lam = np.linspace(
        min(points.slip_ratio.min(), 0.0) - 0.01, max(points.slip_ratio.max(), 0.0) + 0.01, 300
    )
    fig, ax = plt.subplots(figsize=(7.5, 5))
    ax.errorbar(
        points.slip_ratio,
        points.friction,
        yerr=2.0 * points.standard_error,
        fmt="o",
        ms=3,
        color="k",
        label="quasi-static points (±2σ)",
    )
    for fit in fits:
        ax.plot(lam, steady_curve(bench, fit, lam, speed), label=f"{fit.model} ({fit.kind} fit)")
    ax.set_xlabel("slip ratio λ [-]")
    ax.set_ylabel("friction coefficient μ [-]")
    ax.set_title(title or f"quasi-static μ–λ at {speed:.1f} m/s")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_time_series(
    times: np.ndarray,
    observed: np.ndarray,
    predictions: dict[str, np.ndarray],
    dynamic: np.ndarray,
    path: Path,
    title: str,
) -> Path:
    """Observed μ(t) and each model's (dynamic points shaded), with the errors below."""
    plt = _pyplot()
    fig, (top, bottom) = plt.subplots(
        2, 1, figsize=(9, 6), sharex=True, gridspec_kw={"height_ratios": [2, 1]}
    )
    for axis in (top, bottom):
        edges = np.flatnonzero(np.diff(np.r_[0, dynamic.astype(int), 0]))
        for start, end in zip(edges[::2], edges[1::2], strict=True):
            axis.axvspan(times[start], times[min(end, times.size) - 1], color="0.9", lw=0)
    top.plot(times, observed, "k.", ms=2, label="observed")
    for name, values in predictions.items():
        top.plot(times, values, lw=1, label=name)
        bottom.plot(times, values - observed, lw=1, label=name)
    top.set_ylabel("μ [-]")
    bottom.set_ylabel("model − observed")
    bottom.set_xlabel("t [s] (grey: dynamic points — transients and fast sweeps)")
    top.set_title(title)
    top.legend(fontsize=8, ncol=3)
    for axis in (top, bottom):
        axis.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_residuals_vs_slip(
    slip_ratio: dict[str, np.ndarray], residuals: dict[str, np.ndarray], path: Path, title: str
) -> Path:
    """Validation residuals against λ, one panel per model."""
    plt = _pyplot()
    names = list(residuals)
    fig, axes = plt.subplots(
        len(names), 1, figsize=(7.5, 1.8 * len(names) + 1), sharex=True, squeeze=False
    )
    for axis, name in zip(axes[:, 0], names, strict=True):
        axis.plot(slip_ratio[name], residuals[name], ".", ms=2)
        axis.axhline(0.0, color="k", lw=0.8)
        axis.set_ylabel(name, fontsize=8)
        axis.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("slip ratio λ [-]")
    axes[0, 0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
