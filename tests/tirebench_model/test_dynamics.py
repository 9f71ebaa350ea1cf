"""Bench dynamics: sign conventions, voltage handling, equilibria, energy balance (docs/model.md
§2).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tirebench_model.consistency import consistency_report
from tirebench_model.dynamics import BenchDynamics, power_terms
from tirebench_model.friction import make_friction_model
from tirebench_model.operating_point import operating_point
from tirebench_model.parameters import BenchParameters, load_friction_preset
from tirebench_model.simulation import InitialState, simulate_open_loop
from tirebench_model.simulator import BenchSimulator


def _no_load(params: BenchParameters) -> BenchParameters:
    return dataclasses.replace(
        params, load_coefficient=0.0, roller_viscous_friction=0.0, tire_viscous_friction=0.0
    )


@pytest.mark.parametrize("friction", ["cdw1999", "burckhardt_dry_asphalt", "magic_formula_dry"])
def test_traction_brakes_the_tire_and_drives_the_roller(
    bench: BenchParameters, friction: str
) -> None:
    params = _no_load(bench)
    dynamics = BenchDynamics(params, make_friction_model(params, load_friction_preset(friction)))
    w2 = 8.0 / params.roller_radius
    for s, regime in ((-0.5, "traction"), (0.5, "braking")):
        w1 = (params.roller_radius * w2 - s) / params.tire_radius
        z = dynamics.internal_friction_state(dynamics.steady_friction_state(s, w1))
        di, dw1, dw2, _, mu = dynamics.derivatives(0.0, w1, w2, z, 0.0, 0.0)
        if regime == "traction":
            assert mu < 0.0 and dw1 < 0.0 and dw2 > 0.0  # tire braked, roller driven
        else:
            assert mu > 0.0 and dw1 > 0.0 and dw2 < 0.0  # tire driven, roller braked
        # the friction force −μF_n acts on the tire, +μF_n on the roller (Newton's third law)
        assert dw1 * params.tire_axis_inertia == pytest.approx(
            mu * params.normal_load * params.tire_radius, rel=1e-13
        )
        assert dw2 * params.roller_inertia == pytest.approx(
            -mu * params.normal_load * params.roller_radius, rel=1e-13
        )
        assert di == pytest.approx(
            -params.back_emf_constant * w1 / params.armature_inductance, rel=1e-13
        )


def test_brake_torque_decelerates_the_roller(bench: BenchParameters) -> None:
    dynamics = BenchDynamics(bench)
    z = dynamics.internal_friction_state(dynamics.steady_friction_state(-0.25, 68.7))
    free = dynamics.derivatives(0.75, 68.7, 22.2, z, 7.2, 0.0)
    braked = dynamics.derivatives(0.75, 68.7, 22.2, z, 7.2, 0.5)
    assert braked[2] - free[2] == pytest.approx(-0.5 / bench.roller_inertia, rel=1e-12)
    assert braked[:2] == free[:2]


def test_voltage_is_clipped_and_non_finite_commands_apply_zero(bench: BenchParameters) -> None:
    sim = BenchSimulator(bench)
    sim.reset(current=0.75, tire_speed=68.7, roller_speed=22.2)
    assert sim.step(30.0, 1e-3) == 24.0
    assert sim.step(-100.0, 1e-3) == -24.0
    assert sim.step(12.0, 1e-3) == 12.0
    for bad in (math.nan, math.inf, -math.inf, None, "3"):
        assert sim.step(bad, 1e-3) == 0.0  # type: ignore[arg-type]
    assert (sim.voltage_clip_count, sim.non_finite_command_count) == (2, 5)
    # 0 V really is applied: the same step from the same state with a 0 V command matches
    a, b = BenchSimulator(bench), BenchSimulator(bench)
    for sim_ in (a, b):
        sim_.reset(current=0.75, tire_speed=68.7, roller_speed=22.2)
    a.step(math.nan, 1e-3)
    b.step(0.0, 1e-3)
    assert (a.current, a.tire_speed, a.roller_speed) == (b.current, b.tire_speed, b.roller_speed)
    sim.reset()
    assert (sim.voltage_clip_count, sim.non_finite_command_count) == (0, 0)
    with pytest.raises(ValueError, match="duration"):
        sim.step(1.0, 0.0)
    with pytest.raises(ValueError, match="tire_speed"):
        sim.reset(tire_speed=math.nan)
    with pytest.raises(ValueError, match="friction state must have 50"):
        sim.reset(friction_state=np.zeros(3))


@pytest.mark.parametrize(
    "friction",
    [
        ("cdw1999", "lugre_lumped_rolling"),
        ("burckhardt_dry_asphalt", None),
        ("magic_formula_wet", None),
    ],
)
def test_cruise_operating_point_is_an_equilibrium(
    bench: BenchParameters, friction: tuple[str, str | None]
) -> None:
    """The quasi-steady cruise of operating_point holds still in the simulated bench.

    (These models' plant equilibria equal their steady-state maps exactly; for
    lugre_distributed the N-cell plant differs from the closed-form map by O(1/N).)
    """
    preset, model_name = friction
    model = make_friction_model(
        bench, load_friction_preset(preset, **({"model": model_name} if model_name else {}))
    )
    point = operating_point(bench, 8.0, friction_model=model)
    sim = BenchSimulator(bench, model)
    sim.reset(current=point.current, tire_speed=point.tire_speed, roller_speed=point.roller_speed)
    for _ in range(500):
        sim.step(point.voltage, 1e-3)
    assert sim.roller_speed == pytest.approx(point.roller_speed, rel=1e-10)
    assert sim.tire_speed == pytest.approx(point.tire_speed, rel=1e-10)
    assert sim.current == pytest.approx(point.current, rel=1e-9)


def test_stateless_friction_uses_the_steady_map(bench: BenchParameters) -> None:
    result = simulate_open_loop(
        bench,
        lambda t: 7.2 + 4.0 * math.sin(6.0 * t),
        0.5,
        initial=InitialState(0.75, 68.7, 22.2),
        stateless_friction=True,
    )
    model = make_friction_model(bench)
    expected = model.steady_map(result.slip_velocity, result.roller_speed)
    np.testing.assert_allclose(result.friction_coefficient, expected, rtol=1e-12, atol=1e-15)
    assert result.final_friction_state.shape == (0,)
    with pytest.raises(ValueError, match="lugre_lumped"):
        BenchDynamics(
            bench,
            make_friction_model(bench, load_friction_preset("cdw1999", model="lugre_lumped")),
            stateless_friction=True,
        )


def _energy_run(params: BenchParameters, voltage, duration: float, integrator: str):  # noqa: ANN001, ANN202
    point = operating_point(params, 3.0)
    return simulate_open_loop(
        params,
        voltage,
        duration,
        initial=InitialState(point.current, point.tire_speed, point.roller_speed),
        integrator=integrator,
        brake_torque=lambda t: 0.2 if t > 0.5 * duration else 0.0,
    )


@pytest.mark.parametrize("case", ["coast_down", "driven"])
def test_energy_balance_with_a_conservative_motor(
    physical_motor: BenchParameters, case: str
) -> None:
    """K_f = K_m: electrical energy in = Δ(kinetic + magnetic) + losses, to integration
    tolerance."""
    voltage = 0.0 if case == "coast_down" else (lambda t: 22.0 * math.sin(2.0 * math.pi * 1.5 * t))
    for integrator, tolerance in (("adaptive", 1e-9), ("fixed_step", 1e-6)):
        result = _energy_run(physical_motor, voltage, 1.0, integrator)
        ledger = result.energy
        scale = abs(ledger.electrical) + ledger.losses + abs(ledger.stored_change)
        assert ledger.motor_created == 0.0
        assert abs(ledger.residual) < tolerance * scale, (integrator, ledger)
        assert ledger.brake > 0.0 and ledger.friction > 0.0 and ledger.resistive > 0.0
    if case == "coast_down":
        assert (
            result.slip_velocity.max() > 0.0
        )  # the tire brakes the roller: braking regime reached


def test_energy_imbalance_of_the_bench_set_is_the_motor_term(bench: BenchParameters) -> None:
    """With K_f ≠ K_m the imbalance is ∫(K_m − K_f)·i·ω1 dt, and the report says so."""
    result = _energy_run(bench, lambda t: 6.0 + 5.0 * math.sin(2.0 * math.pi * t), 1.0, "adaptive")
    ledger = result.energy
    assert ledger.imbalance == pytest.approx(ledger.motor_created, rel=1e-9)
    assert ledger.motor_created > 10.0 * abs(ledger.electrical - ledger.resistive)
    # independently: the trapezoid rule over the recorded samples
    terms = power_terms(
        bench,
        result.current,
        result.tire_speed,
        result.roller_speed,
        result.friction_coefficient,
        result.voltage_applied,
    )
    created = np.trapezoid(terms[-1], result.time)
    assert created == pytest.approx(ledger.motor_created, rel=1e-4)
    report = consistency_report(bench)
    finding = report.finding("motor_not_conservative")
    assert finding is not None and finding.severity == "warning"
    assert "not energy-conserving" in finding.message
    assert "not energy-conserving" in result.summary()
