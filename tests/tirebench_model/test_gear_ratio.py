"""A gearbox of ratio n between motor and tire (BenchParameters.gear_ratio, docs/model.md §1–2).

The plant reads the tire-axis constants n·K_m, n·K_f and I1 + n²·J_m; these
tests check them against the motor and the tire written as two bodies joined
by an ideal gearbox (ω_m = n·ω1, the tire receives n times the shaft torque).
"""

from __future__ import annotations

import pytest

from tirebench_model.dynamics import BenchDynamics
from tirebench_model.operating_point import operating_point
from tirebench_model.parameters import (
    BenchParameters,
    load_parameter_set,
    parameters_from_mapping,
    parameters_to_mapping,
)
from tirebench_params.ranges import ParameterError

N = 2.5


@pytest.fixture(scope="module")
def bench() -> BenchParameters:
    return load_parameter_set("bench")


@pytest.fixture(scope="module")
def geared(bench: BenchParameters) -> BenchParameters:
    mapping = parameters_to_mapping(bench)
    mapping["gear_ratio"] = N
    return parameters_from_mapping(mapping, source="geared bench")


def test_direct_drive_by_default_and_tire_axis_values_bit_identical(
    bench: BenchParameters,
) -> None:
    assert bench.gear_ratio == 1.0
    # x·1.0 == x in IEEE arithmetic: n = 1 changes no result.
    assert bench.tire_axis_torque_constant == bench.torque_constant
    assert bench.tire_axis_back_emf_constant == bench.back_emf_constant
    assert bench.tire_axis_inertia == bench.tire_inertia + bench.motor_inertia


@pytest.mark.parametrize("bad", [0.0, -1.0, 1000.0, float("nan")])
def test_gear_ratio_outside_its_range_is_named(bench: BenchParameters, bad: float) -> None:
    mapping = parameters_to_mapping(bench)
    mapping["gear_ratio"] = bad
    with pytest.raises(ParameterError, match="gear_ratio"):
        parameters_from_mapping(mapping, source="bad gear")


def test_plant_rates_match_motor_and_tire_joined_by_a_gearbox(geared: BenchParameters) -> None:
    p = geared
    dynamics = BenchDynamics(p)
    w2 = 8.0 / p.roller_radius
    slip = -0.3
    w1 = (p.roller_radius * w2 - slip) / p.tire_radius
    z = dynamics.internal_friction_state(dynamics.steady_friction_state(slip, w1))
    current, voltage = 0.4, 9.0
    di, dw1, _, _, mu = dynamics.derivatives(current, w1, w2, z, voltage, 0.0)

    motor_speed = N * w1  # ω_m = n·ω1
    # Armature: L·di/dt = V − R·i − K_f·ω_m.
    assert p.armature_inductance * di == pytest.approx(
        voltage - p.armature_resistance * current - p.back_emf_constant * motor_speed, rel=1e-12
    )
    # Rotor: J_m·dω_m/dt = K_m·i − T_in; tire: I1·dω1/dt = n·T_in − B·ω1 + μ·F_n·R1.
    shaft_torque = p.torque_constant * current - p.motor_inertia * N * dw1
    assert p.tire_inertia * dw1 == pytest.approx(
        N * shaft_torque - p.tire_viscous_friction * w1 + mu * p.normal_load * p.tire_radius,
        rel=1e-12,
    )


def test_cruise_operating_point_balances_the_motor_shaft(
    bench: BenchParameters, geared: BenchParameters
) -> None:
    direct = operating_point(bench, 8.0)
    point = operating_point(geared, 8.0)
    # The contact (μ, ω1) does not depend on the gearbox; at constant speed the rotor
    # carries T_in = K_m·i and the tire n·T_in = B·ω1 − μ·F_n·R1.
    assert point.tire_speed == pytest.approx(direct.tire_speed, rel=1e-12)
    p = geared
    tire_torque = p.tire_viscous_friction * point.tire_speed - (
        point.friction_coefficient * p.normal_load * p.tire_radius
    )
    assert N * p.torque_constant * point.current == pytest.approx(tire_torque, rel=1e-12)
    assert point.current == pytest.approx(direct.current / N, rel=1e-12)
    assert point.voltage == pytest.approx(
        p.armature_resistance * point.current + p.back_emf_constant * N * point.tire_speed,
        rel=1e-12,
    )
    # Power at the motor shaft K_m·i·ω_m is the tire-axis power.
    assert point.shaft_power == pytest.approx(
        p.torque_constant * point.current * N * point.tire_speed, rel=1e-12
    )
