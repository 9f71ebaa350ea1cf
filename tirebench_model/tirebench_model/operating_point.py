"""Quasi-steady operating points of the bench at a roller surface speed (docs/model.md §2, §4).

At roller surface speed v and surface acceleration a (a = 0: cruise), the
bench equations of §2 give, in the order the inverse model of §4 uses:

    ω2 = v/R2,  ω̇2 = a/R2
    μ  = −(I2·ω̇2 + T_load(ω2) + T_brake)/(F_n·R2)                (4.17) [fix]
    s  : root of μ_ss(s, ω2) = μ on the stable branch              (4.18) [fix]
    ω1 = (R2·ω2 − s)/R1,  ω̇1 ≈ R2·ω̇2/R1
    i  = ((I1 + J_m)·ω̇1 + B·ω1 − μ·F_n·R1)/K_m                    (4.23),(4.24) [fix]
    V  = R·i + K_f·ω1                                             (4.25)

"Quasi-steady": ṡ and L·di/dt are neglected (exact at cruise, a = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .friction import FrictionModel, FrictionPeak, make_friction_model
from .friction.inversion import stable_branch_slip
from .kinematics import SLIP_RATIO_SPEED_FLOOR
from .parameters import BenchParameters
from .roller_load import roller_load_torque


@dataclass(frozen=True)
class OperatingPoint:
    """One quasi-steady operating point; electrical values are NaN if friction cannot carry it.

    Attributes:
        roller_surface_speed: v [m/s]; roller_surface_acceleration: a [m/s²].
        roller_speed: ω2 [rad/s]; tire_speed: ω1 [rad/s].
        friction_coefficient: μ the roller needs [-].
        slip_velocity: s [m/s]; slip_ratio: λ [-].
        friction_peak: the map's peak in the direction of sgn(μ).
        friction_feasible: |μ| ≤ |μ_peak|.
        degenerate_inversion: the map jumps at s = 0 (s = 0 for every feasible μ).
        current: i [A]; voltage: V [V].
        electrical_power: V·i [W]; shaft_power: K_m·i·ω1 [W];
        back_emf_power: K_f·i·ω1 [W]; resistive_power: R·i² [W];
        motor_created_power: (K_m − K_f)·i·ω1 [W], power the motor model creates.
    """

    roller_surface_speed: float
    roller_surface_acceleration: float
    roller_speed: float
    friction_coefficient: float
    slip_velocity: float
    slip_ratio: float
    tire_speed: float
    friction_peak: FrictionPeak
    friction_feasible: bool
    degenerate_inversion: bool
    current: float
    voltage: float
    electrical_power: float
    shaft_power: float
    back_emf_power: float
    resistive_power: float
    motor_created_power: float


def operating_point(
    params: BenchParameters,
    roller_surface_speed: float,
    *,
    roller_surface_acceleration: float = 0.0,
    friction_model: FrictionModel | None = None,
    brake_torque: float = 0.0,
) -> OperatingPoint:
    """The quasi-steady operating point at v [m/s] and a [m/s²] (module docstring)."""
    if not (math.isfinite(roller_surface_speed) and roller_surface_speed != 0.0):
        raise ValueError(
            f"roller surface speed must be finite and non-zero, got {roller_surface_speed!r}"
        )
    model = make_friction_model(params) if friction_model is None else friction_model
    p = params
    w2 = roller_surface_speed / p.roller_radius
    w2_rate = roller_surface_acceleration / p.roller_radius
    mu = -(p.roller_inertia * w2_rate + float(roller_load_torque(p, w2)) + brake_torque) / (
        p.normal_load * p.roller_radius
    )
    inversion = stable_branch_slip(model, mu, w2)
    s = inversion.slip_velocity
    w1 = (p.roller_radius * w2 - s) / p.tire_radius
    w1_rate = p.roller_radius * w2_rate / p.tire_radius
    i = (
        p.tire_axis_inertia * w1_rate
        + p.tire_viscous_friction * w1
        - mu * p.normal_load * p.tire_radius
    ) / p.tire_axis_torque_constant
    voltage = p.armature_resistance * i + p.tire_axis_back_emf_constant * w1
    scale = max(abs(roller_surface_speed), abs(p.tire_radius * w1), SLIP_RATIO_SPEED_FLOOR)
    return OperatingPoint(
        roller_surface_speed=float(roller_surface_speed),
        roller_surface_acceleration=float(roller_surface_acceleration),
        roller_speed=w2,
        friction_coefficient=mu,
        slip_velocity=s,
        slip_ratio=s / scale,
        tire_speed=w1,
        friction_peak=inversion.peak,
        friction_feasible=inversion.feasible,
        degenerate_inversion=inversion.degenerate,
        current=i,
        voltage=voltage,
        electrical_power=voltage * i,
        shaft_power=p.tire_axis_torque_constant * i * w1,
        back_emf_power=p.tire_axis_back_emf_constant * i * w1,
        resistive_power=p.armature_resistance * i * i,
        motor_created_power=(p.tire_axis_torque_constant - p.tire_axis_back_emf_constant) * i * w1,
    )


def speed_limit(
    params: BenchParameters,
    *,
    roller_surface_acceleration: float = 0.0,
    friction_model: FrictionModel | None = None,
    lowest_speed: float = 0.5,
    highest_speed: float = 40.0,
) -> tuple[float, str]:
    """Highest roller surface speed [m/s] the bench reaches quasi-statically, and what limits it.

    Scans v upward from ``lowest_speed`` for the first violation of
    |V| ≤ V_s ("supply_voltage"), |i| ≤ i_max ("current_limit") or
    |μ| ≤ |μ_peak| ("friction"), then locates the crossing by root finding.
    Returns (``highest_speed``, "none") when nothing limits it in range, and
    (NaN, limit) when even ``lowest_speed`` violates one.
    """
    model = make_friction_model(params) if friction_model is None else friction_model

    def margins(v: float) -> dict[str, float]:
        point = operating_point(
            params, v, roller_surface_acceleration=roller_surface_acceleration, friction_model=model
        )
        if not point.friction_feasible:
            friction_margin = abs(point.friction_peak.friction_coefficient) - abs(
                point.friction_coefficient
            )
            return {
                "friction": friction_margin,
                "supply_voltage": math.inf,
                "current_limit": math.inf,
            }
        return {
            "friction": abs(point.friction_peak.friction_coefficient)
            - abs(point.friction_coefficient),
            "supply_voltage": params.supply_voltage - abs(point.voltage),
            "current_limit": params.current_limit - abs(point.current),
        }

    speeds = np.linspace(lowest_speed, highest_speed, 157)
    previous = lowest_speed
    for k, v in enumerate(speeds):
        violated = [name for name, margin in margins(float(v)).items() if margin < 0.0]
        if not violated:
            previous = float(v)
            continue
        if k == 0:
            return math.nan, violated[0]
        limits = []
        for name in violated:
            crossing = brentq(
                lambda speed, name=name: margins(speed)[name], previous, float(v), xtol=1e-9
            )
            limits.append((crossing, name))
        return min(limits)
    return float(highest_speed), "none"
