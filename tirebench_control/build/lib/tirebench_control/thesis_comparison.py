"""The thesis comparison (issue 5 write-up): runs, figures, tables.

``tirebench`` CLI entry: :func:`main` (``python -m tirebench_control.thesis_comparison``).
It runs, with parameter set `bench` (whose motor model is not energy-conserving: every
electrical figure is printed with the set's statement of it,
:meth:`~tirebench_model.parameters.BenchParameters.motor_note`):

* each speed maneuver of the set with the ``lugre_distributed`` plant under
  the corrected backstepping law, its ``thesis_form`` and the PI baseline;
* the corrected law with Burckhardt / Magic Formula maps fitted to the
  plant's steady state (model mismatch);
* the nominal case (plant μ = μ̂, initial s̃(0) = 0.05 m/s, z̃(0) = 0.1 A) at
  T = 1 ms and 0.5 ms, for the Lyapunov floor;
* the k_ω comparison from a 0.2 m/s roller-speed offset, and the 0.02 m/s
  slip kick at 8 m/s cruise;
* the corrected law with the friction-state observer (docs/model.md §5.1, model
  copy of the plant's model) on each maneuver and on the slip kick;

saves the docs/model.md §6 figures under ``--out`` (PNG, matplotlib's Agg
backend) and prints the tables (Markdown) that docs/thesis_comparison.md
quotes.  matplotlib is needed only for the figures: it is not a dependency of
this package, so ``--no-figures`` runs without it.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tirebench_control.closed_loop import ClosedLoopResult
from tirebench_control.closed_loop_result import FloatArray
from tirebench_control.comparison import RunSpec, controller_map, execute_all, parameter_set
from tirebench_control.controller_registry import labels as controller_labels
from tirebench_control.map_fitting import fit_steady_map
from tirebench_control.rate_estimates import (
    roller_speed_error_decay_rate,
    slip_error_decay_rate_quasi_static,
)
from tirebench_model.cli_flags import DEPRECATED_OUT, add_out_option
from tirebench_model.dynamics import BenchDynamics
from tirebench_model.friction import make_friction_model
from tirebench_model.friction.base import FrictionModel
from tirebench_model.friction.lugre import LuGreParameters
from tirebench_model.kinematics import slip_velocity
from tirebench_model.parameters import BenchParameters

if TYPE_CHECKING:  # matplotlib is optional: only the figures' annotations name it
    from matplotlib.figure import Figure

MANEUVERS = ("constant", "ramp", "sinusoid", "braking_ramp")
#: (kind, label) of every registered controller (:mod:`tirebench_control.controller_registry`).
CONTROLLERS = controller_labels()
#: The corrected law with the friction-state observer (model copy), a row of the controllers table.
OBSERVER_ROW = ("backstepping_observer", "corrected law + observer (model copy)")
FITTED = (("burckhardt_fit", "Burckhardt fit"), ("magic_formula_fit", "Magic Formula fit"))
SPEED_OFFSET, K_OMEGA = 0.2, 4.0
KICK_TIME, KICK_SLIP = 0.1, 0.02


def experiment_specs(quick: bool = False) -> dict[tuple[str, ...], RunSpec]:
    """Every run of the comparison, by key."""
    duration = 2.0 if quick else None
    specs: dict[tuple[str, ...], RunSpec] = {}
    for m in MANEUVERS:
        for kind, _ in CONTROLLERS:
            specs["controller", m, kind] = RunSpec(m, controller=kind, duration=duration)
        specs["controller", m, OBSERVER_ROW[0]] = RunSpec(m, observer="model", duration=duration)
        for mu, _ in FITTED:
            specs["mismatch", m, mu] = RunSpec(m, controller_map=mu, duration=duration)
        for period in (1e-3, 5e-4):
            specs["nominal", m, str(period)] = RunSpec(
                m,
                plant_friction="stateless",
                slip_error=0.05,
                current_error=0.1,
                control_period=period,
                duration=2.0 if quick else None,
            )
    for gain in (0.0, K_OMEGA):
        specs["k_omega", str(gain)] = RunSpec(
            "constant",
            plant_friction="stateless",
            speed_offset=SPEED_OFFSET,
            gains=(("roller_speed_gain", gain),),
            duration=2.0 if quick else None,
        )
    specs["kick", "none"] = RunSpec("constant", duration=0.4)
    specs["kick", "slip"] = RunSpec("constant", duration=0.4, slip_kicks=((KICK_TIME, KICK_SLIP),))
    specs["kick", "none", "observer"] = RunSpec("constant", duration=0.4, observer="model")
    specs["kick", "slip", "observer"] = RunSpec(
        "constant", duration=0.4, observer="model", slip_kicks=((KICK_TIME, KICK_SLIP),)
    )
    return specs


def _fmt(value: float, digits: int = 3) -> str:
    if math.isinf(value):
        return "not settled"
    return f"{value:.{digits}g}"


def metrics_table(
    results: dict[tuple[str, ...], ClosedLoopResult],
    group: str,
    variants: Sequence[tuple[str, str]],
) -> str:
    """One Markdown table: maneuver × variant → the §6 figures."""
    header = (
        "| maneuver | controller | ω̃2 RMS / peak [rad/s] | ω̃2 settling [s] | s̃ RMS / peak [m/s] "
        "| s̃ settling [s] "
        "| z̃ RMS [A] | peak i [A] | peak V [V] | saturated [s] | ∫V·i dt [J] | motor-model source "
        "[J] |"
    )
    lines = [header, "|" + "---|" * 12]
    for m in MANEUVERS:
        for key, label in variants:
            r = results[group, m, key]
            x = r.metrics
            lines.append(
                f"| {m} | {label} | {_fmt(x.roller_speed_error.rms)} / "
                f"{_fmt(x.roller_speed_error.peak)} "
                f"| {_fmt(x.roller_speed_error.settling_time)} | {_fmt(x.slip_velocity_error.rms)} "
                "/ "
                f"{_fmt(x.slip_velocity_error.peak)} | {_fmt(x.slip_velocity_error.settling_time)} "
                f"| {_fmt(x.current_error.rms)} | {_fmt(x.peak_current)} | "
                f"{_fmt(x.peak_commanded_voltage)} "
                f"| {_fmt(x.time_saturated)} | {_fmt(x.electrical_energy, 4)} | "
                f"{_fmt(x.energy.motor_model_source, 4)} |"
            )
    return "\n".join(lines)


def nominal_table(results: dict[tuple[str, ...], ClosedLoopResult]) -> str:
    """Where the sampled W first rises, and the floor after that, at T = 1 ms and 0.5 ms."""
    lines = [
        "| maneuver | T [ms] | W(0) [A²] | W decreasing until [s] | W there [A²] | max W "
        "afterwards [A²] "
        "| predicted floor ½(V̇_ed·T/(2Lβ))² [A²] | s̃ settling [s] | identity error: max relative "
        "(W ≥ 1e-8 A²) / max absolute [A²/s] |",
        "|" + "---|" * 9,
    ]
    params = parameter_set("bench")
    for m in MANEUVERS:
        for period in (1e-3, 5e-4):
            r = results["nominal", m, str(period)]
            w = r.lyapunov
            rises = np.flatnonzero(np.diff(w) > 0.0)
            k = int(rises[0]) if rises.size else w.size - 1
            v_dot = float(np.max(np.abs(np.diff(r.reference["voltage"])))) / period
            predicted = 0.5 * (v_dot * period / (2.0 * params.armature_inductance * 500.0)) ** 2
            relative, absolute = _identity_error(r)
            lines.append(
                f"| {m} | {period * 1e3:g} | {w[0]:.3g} | {r.time[k]:.3g} | {w[k]:.2g} | "
                f"{np.max(w[k:]):.2g} "
                f"| {predicted:.2g} | {_fmt(r.metrics.slip_velocity_error.settling_time)} "
                f"| {relative:.1e} / {absolute:.1e} |"
            )
    return "\n".join(lines)


def _identity_error(result: ClosedLoopResult) -> tuple[float, float]:
    """Error of dW/dt (plant RHS) against −γ2·f·s̃² − β·z̃² over the samples.

    Returns (max relative error where W ≥ 1e-8 A², max absolute error [A²/s]).
    """
    params = result.parameters
    s = result.series
    dynamics = BenchDynamics(params, make_friction_model(params), stateless_friction=True)
    worst = absolute = 0.0
    for k in range(s["time"].size - 1):
        di, dw1, dw2, _, _ = dynamics.derivatives(
            s["current"][k],
            s["tire_speed"][k],
            s["roller_speed"][k],
            0.0,
            s["voltage_applied"][k],
            0.0,
        )
        slip_rate = slip_velocity(dw1, dw2, params.tire_radius, params.roller_radius)
        se, ze = s["slip_velocity_error"][k], s["current_error"][k]
        rate = se * (slip_rate - result.reference["slip_velocity_rate"][k]) + ze * (
            di - s["current_reference_rate"][k]
        )
        scale = 50.0 * se * se + 500.0 * ze * ze
        absolute = max(absolute, abs(rate + scale))
        if s["lyapunov"][k] >= 1e-8:
            worst = max(worst, abs(rate + scale) / scale)
    return worst, absolute


def rates_table(results: dict[tuple[str, ...], ClosedLoopResult]) -> str:
    """Fitted decay rates next to the §5 estimates."""
    params = parameter_set("bench")
    mu_hat = controller_map("bench", "plant")
    lines = [
        "| quantity | §5 estimate [1/s] | fitted [1/s] | settling (2 % band) [s] |",
        "|---|---|---|---|",
    ]
    for gain in (0.0, K_OMEGA):
        r = results["k_omega", str(gain)]
        estimate = roller_speed_error_decay_rate(
            params,
            mu_hat,
            float(r.reference["slip_velocity"][0]),
            float(r.reference["roller_speed"][0]),
            gain,
        )
        window = (r.time >= 0.2) & (r.time <= 0.2 + min(1.0, 4.0 / estimate))
        fitted = -np.polyfit(r.time[window], np.log(np.abs(r.roller_speed_error[window])), 1)[0]
        lines.append(
            f"| ω̃2 decay, k_ω = {gain:g} 1/s (stateless plant, Δv(0) = {SPEED_OFFSET} m/s) | "
            f"{estimate:.3f} "
            f"| {fitted:.3f} | {_fmt(r.metrics.roller_speed_error.settling_time)} |"
        )
    base, kicked = results["kick", "none"], results["kick", "slip"]
    difference = kicked.slip_velocity_error - base.slip_velocity_error
    after = kicked.time - KICK_TIME
    window = (after >= 0.03 - 1e-9) & (after <= 0.2 + 1e-9)
    fitted = -np.polyfit(after[window], np.log(np.abs(difference[window])), 1)[0]
    estimate = _kick_decay_estimate(params, mu_hat, base)
    lines.append(
        f"| s̃ decay after a +{KICK_SLIP} m/s slip kick at 8 m/s (lugre_distributed, 30–200 ms) "
        f"| {estimate:.3f} (f = 50) | {fitted:.3f} | – |"
    )
    lines.append(
        observer_kick_row(results["kick", "none", "observer"], results["kick", "slip", "observer"])
    )
    return "\n".join(lines)


def observer_kick_row(base: ClosedLoopResult, kicked: ClosedLoopResult) -> str:
    """The slip kick with the observer: rate fitted while |Δs̃| falls from 80 % to 5 % of the
    kick."""
    difference = kicked.slip_velocity_error - base.slip_velocity_error
    after = kicked.time - KICK_TIME
    start = int(np.argmin(np.abs(after)))
    chosen = []
    for k in range(start, difference.size):
        if abs(difference[k]) < 0.05 * KICK_SLIP:
            break
        if abs(difference[k]) <= 0.8 * KICK_SLIP:
            chosen.append(k)
    fitted = -np.polyfit(after[chosen], np.log(np.abs(difference[chosen])), 1)[0]
    return (
        "| s̃ decay after the same kick with the friction-state observer (model copy, docs/model.md "
        "§5.1; "
        "fitted while |Δs̃| falls from 80 % to 5 % of the kick) | 50.5 (design, μ̂ = μ) | "
        f"{fitted:.3f} | – |"
    )


def fits_table() -> str:
    params = parameter_set("bench")
    return "\n".join(
        f"- {fit_steady_map(params, family).describe()}"
        for family in ("burckhardt", "magic_formula")
    )


def _kick_decay_estimate(
    params: BenchParameters, mu_hat: FrictionModel, base: ClosedLoopResult
) -> float:
    """The §5 quasi-static decay rate of s̃ after the slip kick (f = 50 1/s) [1/s]."""
    lugre = params.friction.values
    assert isinstance(lugre, LuGreParameters), "the bench parameter set's friction is LuGre"
    return slip_error_decay_rate_quasi_static(
        params,
        mu_hat,
        50.0,
        float(base.reference["slip_velocity"][0]),
        float(base.reference["roller_speed"][0]),
        lugre.bristle_stiffness,
        lugre.bristle_damping,
    )


def _figures(results: dict[tuple[str, ...], ClosedLoopResult], output: Path) -> list[Path]:
    # matplotlib is not a dependency of this package: only the figures need it.
    from matplotlib.figure import Figure  # noqa: PLC0415 — optional, imported when drawing

    output.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    def save(fig: Figure, name: str) -> None:
        path = output / name
        fig.savefig(path, dpi=80)
        written.append(path)

    for m in MANEUVERS:
        run = results["controller", m, "backstepping"]
        save(_maneuver_figure(Figure(figsize=(12, 17)), m, run), f"{m}_backstepping.png")
        save(_controllers_figure(Figure(figsize=(10, 9)), m, results), f"{m}_controllers.png")
    save(_nominal_figure(Figure(figsize=(9, 5)), results), "nominal_lyapunov.png")
    save(_decay_figure(Figure(figsize=(11, 4)), results), "decay_rates.png")
    return written


#: A panel of the maneuver figure: title and (values, label) curves against t.
Panel = tuple[str, list[tuple[FloatArray, str]]]


def _maneuver_panels(r: ClosedLoopResult) -> list[Panel | None]:
    """The maneuver figure's panels, row by row; ``None`` is the μ–λ panel."""
    s, ref = r.series, r.reference
    return [
        (
            "roller surface speed [m/s]",
            [(ref["roller_surface_speed"], "v_d"), (s["roller_surface_speed"], "v")],
        ),
        ("dv_d/dt [m/s²]", [(ref["roller_surface_acceleration"], "v̇_d")]),
        ("roller speed [rad/s]", [(ref["roller_speed"], "ω2d"), (s["roller_speed"], "ω2")]),
        ("ω̃2 = ω2 − ω2d [rad/s]", [(s["roller_speed_error"], "ω̃2")]),
        ("slip velocity [m/s]", [(ref["slip_velocity"], "s_d"), (s["slip_velocity"], "s")]),
        ("s̃ = s − s_d [m/s]", [(s["slip_velocity_error"], "s̃")]),
        (
            "friction coefficient [-]",
            [
                (ref["friction_coefficient"], "μ_d"),
                (s["friction_coefficient"], "μ (plant)"),
                (s["estimated_friction"], "μ̂ (map)"),
            ],
        ),
        None,
        (
            "current [A]",
            [(s["current_reference"], "i*"), (s["current"], "i"), (ref["current"], "i_ad")],
        ),
        ("z̃ = i − i* [A]", [(s["current_error"], "z̃")]),
        (
            "voltage [V]",
            [
                (s["voltage_unsaturated"], "V commanded"),
                (s["voltage_applied"], "V applied"),
                (ref["voltage"], "V_ed"),
            ],
        ),
        ("W = ½γ2·s̃² + ½z̃² [A²]", [(s["lyapunov"], "W")]),
    ]


def _maneuver_figure(fig: Figure, m: str, r: ClosedLoopResult) -> Figure:
    """Every §6 signal of the corrected law on maneuver ``m``, and μ against λ."""
    params = parameter_set("bench")
    mu_hat = controller_map("bench", "plant")
    s, t = r.series, r.time
    ax = fig.subplots(6, 2, sharex=False)
    for axis, panel in zip(ax.ravel(), _maneuver_panels(r), strict=True):
        if panel is None:
            lam = np.linspace(-0.3, 0.3, 400)
            speed = float(np.median(s["roller_surface_speed"]))
            slip = np.where(lam > 0.0, lam * speed, lam * speed / (1.0 + lam))
            axis.plot(
                lam,
                mu_hat.steady_map(slip, speed / params.roller_radius),
                "k-",
                lw=0.8,
                label=f"μ_ss at {speed:.3g} m/s",
            )
            axis.plot(
                s["slip_ratio"], s["friction_coefficient"], "C1.", ms=1.5, label="μ vs λ (run)"
            )
            axis.set_xlabel("slip ratio λ [-]")
            axis.set_title("μ vs λ")
            axis.legend(fontsize=7)
            axis.grid(alpha=0.3)
            continue
        title, curves = panel
        for values, label in curves:
            # W reaches 1e-30 on the exact start; clip for a readable log axis.
            shown = np.maximum(values, 1e-16) if title.startswith("W") else values
            axis.plot(t, shown, lw=1.0, label=label)
        axis.set_title(title, fontsize=9)
        if title.startswith("W"):
            axis.set_yscale("log")
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7)
        axis.set_xlabel("t [s]", fontsize=8)
    note = params.motor_note()
    fig.suptitle(
        f"{m}: corrected backstepping, plant lugre_distributed, set 'bench'"
        + ("" if note is None else f"\n{note}"),
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.975))
    return fig


def _controllers_figure(
    fig: Figure, m: str, results: dict[tuple[str, ...], ClosedLoopResult]
) -> Figure:
    """ω̃2, s̃ and V of every controller and every fitted map on maneuver ``m``."""
    ax = fig.subplots(3, 1, sharex=True)
    for key, label in CONTROLLERS + FITTED:
        group = "mismatch" if key.endswith("_fit") else "controller"
        rr = results[group, m, key]
        style = "--" if group == "mismatch" else "-"
        ax[0].plot(rr.time, rr.roller_speed_error, style, lw=1.0, label=label)
        ax[1].plot(rr.time, rr.slip_velocity_error, style, lw=1.0, label=label)
        ax[2].plot(rr.time, rr.voltage_command, style, lw=1.0, label=label)
    for axis, title in zip(
        ax,
        ("ω̃2 [rad/s]", "s̃ [m/s] (relative to each run's own s_d)", "V commanded [V]"),
        strict=True,
    ):
        axis.set_title(title, fontsize=9)
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7)
    ax[2].set_xlabel("t [s]")
    fig.suptitle(
        f"{m}: controllers and controller maps (plant lugre_distributed, set 'bench')",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return fig


def _nominal_figure(fig: Figure, results: dict[tuple[str, ...], ClosedLoopResult]) -> Figure:
    """The sampled W of the nominal case at both periods, every maneuver."""
    ax = fig.subplots(1, 1)
    for i, m in enumerate(MANEUVERS):
        for period, style in ((1e-3, "-"), (5e-4, ":")):
            rr = results["nominal", m, str(period)]
            ax.semilogy(
                rr.time,
                np.maximum(rr.lyapunov, 1e-20),
                style,
                color=f"C{i}",
                lw=1.0,
                label=f"{m}, T = {period * 1e3:g} ms",
            )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("W [A²]")
    ax.set_title(
        "Nominal case (plant μ = μ̂): sampled W from s̃(0) = 0.05 m/s, z̃(0) = 0.1 A", fontsize=10
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def _decay_figure(fig: Figure, results: dict[tuple[str, ...], ClosedLoopResult]) -> Figure:
    """ω̃2 with and without k_ω, and |Δs̃| after the slip kick against the §5 rates."""
    params = parameter_set("bench")
    mu_hat = controller_map("bench", "plant")
    ax = fig.subplots(1, 2)
    for gain in (0.0, K_OMEGA):
        rr = results["k_omega", str(gain)]
        ax[0].plot(rr.time, rr.roller_speed_error, label=f"k_ω = {gain:g} 1/s")
    ax[0].set_title(f"ω̃2 from Δv(0) = {SPEED_OFFSET} m/s at 8 m/s (μ = μ̂)", fontsize=9)
    ax[0].set_xlabel("t [s]")
    ax[0].legend()
    ax[0].grid(alpha=0.3)
    base, kicked = results["kick", "none"], results["kick", "slip"]
    after = kicked.time - KICK_TIME
    keep = after >= 0.0
    ax[1].semilogy(
        after[keep],
        np.abs(kicked.slip_velocity_error - base.slip_velocity_error)[keep],
        label="|Δs̃| (kicked − undisturbed)",
    )
    estimate = _kick_decay_estimate(params, mu_hat, base)
    anchor = np.abs(kicked.slip_velocity_error - base.slip_velocity_error)[
        np.argmin(np.abs(after - 0.03))
    ]
    guide = after[keep] >= 0.03
    ax[1].semilogy(
        after[keep][guide],
        anchor * np.exp(-estimate * (after[keep][guide] - 0.03)),
        "k--",
        label=f"§5 quasi-static rate {estimate:.2f} 1/s",
    )
    ax[1].semilogy(
        after[keep], KICK_SLIP * np.exp(-50.0 * after[keep]), "k:", label="f = 50 1/s (μ = μ̂)"
    )
    ax[1].set_ylim(1e-5, 0.05)
    ax[1].set_title("slip kick +0.02 m/s at 8 m/s, plant lugre_distributed", fontsize=9)
    ax[1].set_xlabel("time after the kick [s]")
    ax[1].legend(fontsize=7)
    ax[1].grid(alpha=0.3)
    fig.tight_layout()
    return fig


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tirebench thesis-comparison",
        description=(
            "Closed-loop runs of the thesis maneuvers: docs/model.md §6 figures and tables "
            "(parameter set 'bench')."
        ),
    )
    add_out_option(
        parser,
        type=Path,
        default=Path("docs/figures"),
        help="directory for the PNG figures (default docs/figures)",
        deprecated=DEPRECATED_OUT,
    )
    parser.add_argument("--workers", type=int, default=None, help="processes (default: CPU count)")
    parser.add_argument("--quick", action="store_true", help="2 s of each maneuver (a smoke run)")
    parser.add_argument("--no-figures", action="store_true", help="tables only")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    specs = experiment_specs(args.quick)
    keys = list(specs)
    results = dict(
        zip(keys, execute_all([specs[k] for k in keys], workers=args.workers), strict=True)
    )
    note = parameter_set("bench").motor_note()
    if note is not None:
        print(f"{note}\n")
    print("## Controllers (plant lugre_distributed, μ̂ = its steady-state map)\n")
    print(
        metrics_table(
            results, "controller", [(k, label) for k, label in CONTROLLERS] + [OBSERVER_ROW]
        )
    )
    print("\n## Model mismatch (corrected law, μ̂ fitted)\n")
    print(fits_table() + "\n")
    print(metrics_table(results, "mismatch", list(FITTED)))
    print("\n## Nominal case (plant μ = μ̂): Lyapunov decay and zero-order-hold floor\n")
    print(nominal_table(results))
    print("\n## Decay rates\n")
    print(rates_table(results))
    if not args.no_figures:
        written = _figures(results, args.out)
        print("\nfigures: " + ", ".join(str(p) for p in written))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
