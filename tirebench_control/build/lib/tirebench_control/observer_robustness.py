"""Robustness of the backstepping law with and without the friction-state observer (issue 19).

``python -m tirebench_control.observer_robustness [--out docs/observer_robustness.md]``
runs every case of :data:`CASES` with every observer variant of
:data:`VARIANTS` on the `bench` set (10 s maneuvers, 1 ms period, offline
closed loop — which a lockstep run equals) and prints the markdown table
that docs/observer_robustness.md holds, followed by the goal checks of the
issue.  ``--rows CASE/VARIANT ...`` prints only those rows (the test
regenerates one and compares it with the docs).

Every figure is measured from the plant's true state: s̃ = s − s_ref (s_ref as
the law tracked it), ω̃2 = ω2 − ω2d, μ the plant's friction — so the sensor
case reports what the bench did, not what the noisy controller believed.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tirebench_control.closed_loop import ClosedLoopResult
from tirebench_control.comparison import RunSpec, execute_all, parameter_set

#: Injection gain and innovation filter the docs choose for noise-free ω̇2 (docs/observer.md).
CHOSEN_GAIN = 30.0
#: With the device simulator's sensors: a small gain behind a 50 ms innovation filter.
NOISY_GAIN, NOISY_FILTER = 1.0, 0.05
#: k_ω of the roller-speed loop combined with the observer [1/s].
ROLLER_SPEED_GAIN = 5.0


@dataclass(frozen=True)
class Case:
    """One plant/controller situation: the spec fields that differ from nominal."""

    name: str
    description: str
    maneuver: str = "sinusoid"
    plant_overrides: tuple[tuple[str, object], ...] = ()
    observer_friction: tuple[tuple[str, object], ...] = ()
    sensors: bool = False
    gains: tuple[tuple[str, object], ...] = ()


@dataclass(frozen=True)
class Variant:
    name: str
    observer: str = "none"
    gain: float = CHOSEN_GAIN
    filter: float = 0.0


NONE = Variant("none")
MODEL = Variant("model copy", "model")
INJECTION = Variant(f"injection L_o={CHOSEN_GAIN:g}", "injection")
NOISY_INJECTION = Variant(
    f"injection L_o={NOISY_GAIN:g}, τ_ν={NOISY_FILTER * 1e3:g} ms",
    "injection",
    NOISY_GAIN,
    NOISY_FILTER,
)
VARIANTS = (NONE, MODEL, INJECTION)

K_OMEGA = (("roller_speed_gain", ROLLER_SPEED_GAIN),)
CASES: tuple[Case, ...] = (
    Case("nominal", "plant = observer = lugre_distributed N=50 (cdw1999)"),
    Case("nominal ramp", "as nominal, ramp 4→8 m/s", maneuver="ramp"),
    Case("k_ω", f"nominal with k_ω = {ROLLER_SPEED_GAIN:g} 1/s", gains=K_OMEGA),
    Case(
        "k_ω ramp",
        f"nominal ramp with k_ω = {ROLLER_SPEED_GAIN:g} 1/s",
        maneuver="ramp",
        gains=K_OMEGA,
    ),
    Case(
        "N200/N20",
        "plant N=200, observer N=20",
        plant_overrides=(("cell_count", 200),),
        observer_friction=(("cell_count", 20),),
    ),
    Case(
        "N200/rolling",
        "plant N=200, observer lugre_lumped_rolling",
        plant_overrides=(("cell_count", 200),),
        observer_friction=(("model", "lugre_lumped_rolling"),),
    ),
    Case(
        "cdw2003",
        "plant preset cdw2003, controller (map, trajectory, observer) cdw1999",
        plant_overrides=(("preset", "cdw2003"),),
    ),
    Case(
        "σ0 +20%",
        "plant σ0 = 48 1/m (controller 40)",
        plant_overrides=(("bristle_stiffness", 48.0),),
    ),
    Case("σ0 −20%", "plant σ0 = 32 1/m", plant_overrides=(("bristle_stiffness", 32.0),)),
    Case(
        "σ1 +20%",
        "plant σ1 = 5.938 s/m (controller 4.949)",
        plant_overrides=(("bristle_damping", 4.9487 * 1.2),),
    ),
    Case("σ1 −20%", "plant σ1 = 3.959 s/m", plant_overrides=(("bristle_damping", 4.9487 * 0.8),)),
    Case(
        "sensors",
        "device-simulator encoders (4096/rev, Kalman 150 rad/s) and current ADC (12 bit, 5 mA "
        "noise)",
        sensors=True,
    ),
    Case(
        "sensors k_ω",
        f"as sensors, with k_ω = {ROLLER_SPEED_GAIN:g} 1/s",
        sensors=True,
        gains=K_OMEGA,
    ),
)


def variants_of(case: Case) -> tuple[Variant, ...]:
    return VARIANTS + ((NOISY_INJECTION,) if case.sensors else ())


def spec_of(case: Case, variant: Variant) -> RunSpec:
    return RunSpec(
        case.maneuver,
        gains=case.gains,
        observer=variant.observer,
        observer_gain=variant.gain,
        observer_filter=variant.filter,
        observer_friction=case.observer_friction if variant.observer != "none" else (),
        plant_overrides=case.plant_overrides,
        sensors=case.sensors,
        label=f"{case.name}/{variant.name}",
    )


@dataclass(frozen=True)
class Row:
    """The measured figures of one run (true plant state)."""

    case: str
    variant: str
    slip_rms: float
    slip_peak: float
    slip_peak_after_1s: float
    roller_rms: float
    friction_rms: float
    peak_voltage: float
    peak_current: float
    time_saturated: float

    def markdown(self) -> str:
        return (
            f"| {self.case} | {self.variant} | {1e3 * self.slip_rms:.3g} | "
            f"{1e3 * self.slip_peak:.3g} | "
            f"{1e3 * self.slip_peak_after_1s:.3g} | {self.roller_rms:.3g} | "
            f"{self.friction_rms:.3g} | "
            f"{self.peak_voltage:.3g} | {self.peak_current:.3g} | {self.time_saturated:.3g} |"
        )


HEADER = (
    "| case | observer | s̃ RMS [mm/s] | s̃ peak [mm/s] | s̃ peak t≥1 s [mm/s] | ω̃2 RMS [rad/s] | "
    "RMS(μ−μ_d) | peak V [V] | peak i [A] | saturated [s] |\n"
    "|---|---|---|---|---|---|---|---|---|---|"
)


def row_of(case: Case, variant: Variant, result: ClosedLoopResult) -> Row:
    s = result.series
    slip_error = s["slip_velocity"] - s["slip_reference"]
    roller_error = s["roller_speed"] - result.reference["roller_speed"]
    friction_error = s["friction_coefficient"] - result.reference["friction_coefficient"]
    after = s["time"] >= 1.0
    finite = np.all(np.isfinite(slip_error))
    return Row(
        case.name,
        variant.name,
        float(np.sqrt(np.mean(slip_error**2))) if finite else math.nan,
        float(np.max(np.abs(slip_error))) if finite else math.nan,
        float(np.max(np.abs(slip_error[after]))) if finite else math.nan,
        float(np.sqrt(np.mean(roller_error**2))),
        float(np.sqrt(np.mean(friction_error**2))),
        result.metrics.peak_commanded_voltage,
        result.metrics.peak_current,
        result.metrics.time_saturated,
    )


def run_rows(pairs: Sequence[tuple[Case, Variant]], workers: int = 2) -> list[Row]:
    results = execute_all([spec_of(c, v) for c, v in pairs], workers=workers)
    return [row_of(c, v, r) for (c, v), r in zip(pairs, results, strict=True)]


def all_pairs() -> list[tuple[Case, Variant]]:
    return [(case, variant) for case in CASES for variant in variants_of(case)]


def find_pair(label: str) -> tuple[Case, Variant]:
    """``CASE/VARIANT`` (names as in the table) → the pair."""
    for case, variant in all_pairs():
        if f"{case.name}/{variant.name}" == label:
            return case, variant
    allowed = ", ".join(f"{c.name}/{v.name}" for c, v in all_pairs())
    raise ValueError(f"no row {label!r}; rows: {allowed}")


def goal_checks(rows: Sequence[Row]) -> list[str]:
    """The issue's goals, each PASS/MISS with the figures (the verdict in docs/observer.md
    explains)."""
    by = {(r.case, r.variant): r for r in rows}
    out = []

    def check(ok: bool, text: str) -> None:
        out.append(f"- {'PASS' if ok else 'MISS'}: {text}")

    for case in ("σ0 +20%", "σ0 −20%"):
        r = by.get((case, INJECTION.name))
        if r:
            check(
                r.slip_peak_after_1s <= 0.01,
                f"{case}, {INJECTION.name}: sinusoid peak |s̃| after 1 s "
                f"{1e3 * r.slip_peak_after_1s:.3g} mm/s ≤ 10 mm/s (model copy: "
                f"{1e3 * by[(case, MODEL.name)].slip_peak_after_1s:.3g} mm/s)",
            )
    for case, base in (("k_ω", "nominal"), ("k_ω ramp", "nominal ramp")):
        for variant in (MODEL, INJECTION):
            r, ref = by.get((case, variant.name)), by.get((base, NONE.name))
            if r and ref:
                slip_ok = (
                    r.slip_peak_after_1s <= 0.01
                    if case == "k_ω"
                    else r.slip_rms * 5.0 <= ref.slip_rms and r.slip_peak * 5.0 <= ref.slip_peak
                )
                check(
                    r.roller_rms <= ref.roller_rms and slip_ok,
                    f"{case}, {variant.name}: ω̃2 RMS {r.roller_rms:.3g} rad/s ≤ "
                    f"{ref.roller_rms:.3g} without "
                    f"observer and k_ω, s̃ goal {'held' if slip_ok else 'NOT held'}",
                )
    for case in ("sensors", "sensors k_ω"):
        sensor_none = by.get((case, NONE.name))
        for variant in (MODEL, INJECTION, NOISY_INJECTION):
            r = by.get((case, variant.name))
            if r is None or sensor_none is None:
                continue
            worse = [
                name
                for name, a, b in (
                    ("s̃ RMS", r.slip_rms, sensor_none.slip_rms),
                    ("s̃ peak", r.slip_peak, sensor_none.slip_peak),
                    ("ω̃2 RMS", r.roller_rms, sensor_none.roller_rms),
                    ("RMS(μ−μ_d)", r.friction_rms, sensor_none.friction_rms),
                    ("peak V", r.peak_voltage, sensor_none.peak_voltage),
                    ("peak i", r.peak_current, sensor_none.peak_current),
                )
                if not a <= b
            ]
            check(
                not worse,
                f"{case}, {variant.name}: no figure worse than without observer"
                + (f" — worse: {', '.join(worse)}" if worse else ""),
            )
    return out


def render(rows: Sequence[Row]) -> str:
    note = parameter_set("bench").motor_note()
    motor = "" if note is None else f" ({note}; irrelevant to these tracking figures)"
    lines = [
        "<!-- generated by: python -m tirebench_control.observer_robustness --out "
        "docs/observer_robustness.md -->",
        "# Observer robustness table (issue 19)",
        "",
        f"Parameter set `bench`{motor}, "
        "plant `lugre_distributed` N = 50 with `cdw1999` unless the case says "
        "otherwise, "
        "10 s maneuvers at T = 1 ms, steady start, offline closed loop (a lockstep run over DDS "
        "equals it, "
        "tests/tirebench_bringup/test_lockstep_run.py).  Every figure is from the plant's true "
        "state.  "
        "Maneuver: sinusoid 6 + 2·sin(2π·0.2·t) m/s unless the case says ramp.  Case descriptions:",
        "",
        *[f"- **{c.name}**: {c.description}" for c in CASES],
        "",
        HEADER,
        *[r.markdown() for r in rows],
        "",
        "## Goal checks (computed from the table)",
        "",
        *goal_checks(rows),
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="write the document there (default: print it)")
    parser.add_argument(
        "--rows", nargs="+", metavar="CASE/VARIANT", help="print only these table rows"
    )
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    try:
        pairs = [find_pair(label) for label in args.rows] if args.rows else all_pairs()
    except ValueError as error:
        print(f"observer_robustness: {error}", file=sys.stderr)
        return 2
    rows = run_rows(pairs, args.workers)
    if args.rows:
        print("\n".join(r.markdown() for r in rows))
        return 0
    text = render(rows)
    if args.out:
        args.out.write_text(text, encoding="utf-8")
    else:
        print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
