"""Consistency report of a parameter set: the findings of docs/model.md §4 and §7.

For a parameter set and a reference speed (default the thesis cruise, 8 m/s)
the report states, with numbers:

* whether the motor model conserves energy (K_f = K_m) and, if not, the power
  it creates at the reference cruise — on ``bench``: ≈ 47 W of shaft power
  from ≈ 5 W of electrical input;
* whether friction can carry the reference cruise, |μ_d| = T_load/(F_n·R2)
  against the peak of the steady-state map (``thesis_2008``: |μ_d| ≈ 2.2 > μ_s);
* whether the slip inversion is degenerate (a map that jumps at s = 0);
* σ2 < 0 (viscous friction falling with slip);
* the cruise's voltage and current against V_s and i_max, and the highest
  speed the bench reaches at cruise and while accelerating
  (``bench_physical_motor``: ≈ 70 V needed at 8 m/s; ≈ 3.0 m/s, ≈ 2.4 m/s);
* the reference masses against the inertias and the normal load
  (I1 = ½m1R1², I2 = ½m2R2², F_n = m_eq·g/4);
* the electrical time constant L/R and the fixed-step sub-steps per period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from .friction import FrictionModel, make_friction_model
from .operating_point import OperatingPoint, operating_point, speed_limit
from .parameters import BenchParameters, LuGreParameters
from .simulator import BenchSimulator

Severity = Literal["info", "warning", "error"]


@dataclass(frozen=True)
class Finding:
    """One statement of the report.

    Attributes:
        code: stable identifier (e.g. ``"motor_not_conservative"``).
        severity: ``"info"``, ``"warning"`` (the set runs but misleads) or
            ``"error"`` (the reference maneuver is impossible).
        message: the statement, with numbers.
        values: the numbers, by name (SI units).
    """

    code: str
    severity: Severity
    message: str
    values: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class ConsistencyReport:
    """Findings for one parameter set at one reference speed."""

    parameter_set: str
    friction_model: str
    reference_speed: float
    reference_acceleration: float
    cruise: OperatingPoint
    findings: tuple[Finding, ...]

    def finding(self, code: str) -> Finding | None:
        return next((f for f in self.findings if f.code == code), None)

    @property
    def codes(self) -> list[str]:
        return [f.code for f in self.findings]

    def format(self) -> str:
        lines = [
            f"consistency report for parameter set {self.parameter_set!r} "
            f"(friction {self.friction_model}, reference cruise {self.reference_speed:g} m/s)"
        ]
        for f in self.findings:
            lines.append(f"[{f.severity.upper()}] {f.code}: {f.message}")
        return "\n".join(lines)


def consistency_report(
    params: BenchParameters,
    *,
    reference_speed: float = 8.0,
    reference_acceleration: float = 1.0,
    friction_model: FrictionModel | None = None,
    relative_tolerance: float = 0.01,
) -> ConsistencyReport:
    """Check a parameter set (module docstring).

    Args:
        params: the parameter set.
        reference_speed: cruise roller surface speed v [m/s] of the checks.
        reference_acceleration: surface acceleration [m/s²] for the
            "while accelerating" speed limit.
        friction_model: the map used (default the set's own friction model).
        relative_tolerance: mismatch above which a reference-mass check warns.
    """
    model = make_friction_model(params) if friction_model is None else friction_model
    cruise = operating_point(params, reference_speed, friction_model=model)
    findings = [
        _motor_finding(params, cruise, reference_speed),
        _cruise_friction_finding(params, cruise, model, reference_speed),
        *_slip_inversion_findings(cruise, model),
        *_viscous_friction_findings(params),
        *_cruise_supply_findings(params, cruise, reference_speed),
        _speed_limit_finding(params, model, reference_speed, reference_acceleration),
        *_reference_mass_findings(params, relative_tolerance),
        _time_scale_finding(params, cruise, model),
    ]
    return ConsistencyReport(
        parameter_set=params.name,
        friction_model=model.name,
        reference_speed=float(reference_speed),
        reference_acceleration=float(reference_acceleration),
        cruise=cruise,
        findings=tuple(findings),
    )


def _motor_finding(p: BenchParameters, cruise: OperatingPoint, v: float) -> Finding:
    """Whether the motor model conserves energy (K_f = K_m), and what it creates if not."""
    note = p.motor_note()
    if note is None:
        return Finding(
            "motor_conservative",
            "info",
            f"K_f = K_m = {p.torque_constant:g}: the motor model conserves energy",
        )
    rolling_speed = v / p.tire_radius
    created_per_ampere = (
        p.tire_axis_torque_constant - p.tire_axis_back_emf_constant
    ) * rolling_speed
    values = {
        "torque_constant": p.torque_constant,
        "back_emf_constant": p.back_emf_constant,
        "created_power_per_ampere": created_per_ampere,
    }
    text = (
        f"{note}; it creates (K_m − K_f)·i·ω1 = {created_per_ampere:.4g} W per ampere at "
        f"ω1 = v/R1 = {rolling_speed:.4g} rad/s"
    )
    if cruise.friction_feasible:
        values.update(
            shaft_power=cruise.shaft_power,
            electrical_power=cruise.electrical_power,
            created_power=cruise.motor_created_power,
            current=cruise.current,
        )
        text += (
            f"; the {v:g} m/s cruise (i = {cruise.current:.4g} A) delivers "
            f"{cruise.shaft_power:.4g} W of shaft "
            f"power from {cruise.electrical_power:.4g} W of electrical input (created: "
            f"{cruise.motor_created_power:.4g} W)"
        )
    return Finding("motor_not_conservative", "warning", text, values)


def _cruise_friction_finding(
    p: BenchParameters, cruise: OperatingPoint, model: FrictionModel, v: float
) -> Finding:
    """Whether friction can carry the reference cruise: |μ_d| against the map's peak."""
    needed = abs(cruise.friction_coefficient)
    reach = abs(cruise.friction_peak.friction_coefficient)
    values = {
        "friction_needed": needed,
        "friction_peak": reach,
        "peak_slip": cruise.friction_peak.slip_velocity,
    }
    if cruise.friction_feasible:
        return Finding(
            "cruise_friction",
            "info",
            f"the {v:g} m/s cruise needs |μ_d| = T_load/(F_n·R2) = {needed:.4g} ≤ peak "
            f"{reach:.4g} "
            f"(slip s = {cruise.slip_velocity:.4g} m/s, λ = {cruise.slip_ratio:.4g})",
            values,
        )
    return Finding(
        "cruise_friction_infeasible",
        "error",
        f"the {v:g} m/s cruise needs |μ_d| = C_ax·v²/F_n + B2·ω2/(F_n·R2) = {needed:.4g} > "
        "the peak "
        f"|μ| = {reach:.4g} of the {model.name} map: the maneuver is infeasible with "
        f"C_ax = {p.load_coefficient:g} N·s²/m²",
        values,
    )


def _slip_inversion_findings(cruise: OperatingPoint, model: FrictionModel) -> list[Finding]:
    """A map that jumps at s = 0 makes the slip inversion of docs/model.md §4 degenerate."""
    if not (cruise.degenerate_inversion or not model.continuous_map):
        return []
    reach = abs(cruise.friction_peak.friction_coefficient)
    return [
        Finding(
            "degenerate_slip_inversion",
            "error",
            f"the {model.name} steady-state map jumps at s = 0 (μ_ss = sgn(s)·g(s) + σ2·s): "
            "every "
            f"|μ_d| < {reach:.4g} gives s_d = 0, so the slip inversion of docs/model.md §4 is "
            "degenerate",
            {"jump": reach},
        )
    ]


def _viscous_friction_findings(p: BenchParameters) -> list[Finding]:
    """σ2 < 0: a LuGre viscous friction that falls with slip (docs/model.md §3)."""
    lugre = p.friction.values
    if not (isinstance(lugre, LuGreParameters) and lugre.viscous_friction < 0.0):
        return []
    return [
        Finding(
            "negative_viscous_friction",
            "warning",
            f"σ2 = {lugre.viscous_friction:g} s/m < 0: viscous friction falls with slip "
            "(the thesis's sign slip; Canudas de Wit & Tsiotras use +0.0018)",
            {"viscous_friction": lugre.viscous_friction},
        )
    ]


def _cruise_supply_findings(p: BenchParameters, cruise: OperatingPoint, v: float) -> list[Finding]:
    """The cruise's voltage and current against V_s and i_max (a feasible cruise only)."""
    if not cruise.friction_feasible:
        return []
    severity: Severity = (
        "error"
        if abs(cruise.voltage) > p.supply_voltage or abs(cruise.current) > p.current_limit
        else "info"
    )
    return [
        Finding(
            "cruise_supply",
            severity,
            f"the {v:g} m/s cruise needs V = R·i + K_f·ω1 = {cruise.voltage:.4g} V (supply "
            f"±{p.supply_voltage:g} V) "
            f"and i = {cruise.current:.4g} A (limit {p.current_limit:g} A)",
            {"voltage": cruise.voltage, "current": cruise.current},
        )
    ]


def _speed_limit_finding(
    p: BenchParameters, model: FrictionModel, v: float, reference_acceleration: float
) -> Finding:
    """The highest roller surface speed at cruise and while accelerating, and what limits it."""
    cruise_limit, cruise_reason = speed_limit(p, friction_model=model)
    accel_limit, accel_reason = speed_limit(
        p, roller_surface_acceleration=reference_acceleration, friction_model=model
    )
    return Finding(
        "speed_limit",
        "warning" if cruise_limit < v else "info",
        f"highest quasi-steady roller surface speed: {cruise_limit:.4g} m/s at cruise (limited "
        f"by {cruise_reason}), "
        f"{accel_limit:.4g} m/s while accelerating at {reference_acceleration:g} m/s² (limited "
        f"by {accel_reason})",
        {"cruise_speed_limit": cruise_limit, "accelerating_speed_limit": accel_limit},
    )


def _reference_mass_findings(p: BenchParameters, relative_tolerance: float) -> list[Finding]:
    """The reference masses against the inertias and the normal load (docs/model.md §1)."""
    findings = []
    for code, value, expected, text in (
        (
            "tire_inertia_vs_mass",
            p.tire_inertia,
            0.5 * p.tire_mass * p.tire_radius**2,
            "I1 vs ½·m1·R1²",
        ),
        (
            "roller_inertia_vs_mass",
            p.roller_inertia,
            0.5 * p.roller_mass * p.roller_radius**2,
            "I2 vs ½·m2·R2²",
        ),
        (
            "normal_load_vs_mass",
            p.normal_load,
            p.quarter_vehicle_mass * p.gravity / 4.0,
            "F_n vs m_eq·g/4",
        ),
    ):
        if expected > 0.0:
            mismatch = value / expected - 1.0
            findings.append(
                Finding(
                    code,
                    "warning" if abs(mismatch) > relative_tolerance else "info",
                    f"{text}: {value:.6g} vs {expected:.6g} ({mismatch * 100:+.2f} %)",
                    {"value": value, "from_mass": expected},
                )
            )
    return findings


def _time_scale_finding(
    p: BenchParameters, cruise: OperatingPoint, model: FrictionModel
) -> Finding:
    """The electrical time constant L/R and the fixed-step sub-steps per 1 ms at the cruise."""
    sim = BenchSimulator(p, model)
    if cruise.friction_feasible:
        sim.reset(
            current=cruise.current, tire_speed=cruise.tire_speed, roller_speed=cruise.roller_speed
        )
        substeps: float = sim.substep_count(1e-3)
        step_text = (
            f"; the fixed-step integrator takes {substeps} sub-step(s) per 1 ms at the cruise"
        )
    else:
        substeps, step_text = math.nan, ""
    return Finding(
        "time_scales",
        "info",
        "electrical time constant L/R = "
        f"{p.armature_inductance / p.armature_resistance * 1e3:.3g} ms{step_text}",
        {
            "electrical_time_constant": p.armature_inductance / p.armature_resistance,
            "substeps_per_ms": substeps,
        },
    )
