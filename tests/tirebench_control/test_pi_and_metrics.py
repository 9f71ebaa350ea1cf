"""PI baseline design claims, anti-windup, and the §6 metrics against closed forms."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tirebench_control.closed_loop import run_closed_loop
from tirebench_control.gains import PIGains
from tirebench_control.metrics import settling_time
from tirebench_control.pi_baseline import CascadedPIController
from tirebench_control.signals import Measurement, reference_point
from tirebench_control.slip_dynamics import SlipDynamics
from tirebench_model.friction import make_friction_model
from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import BenchParameters
from tirebench_trajectory.initial_state import initial_bench_state


def test_pi_coefficients_follow_the_bandwidths(bench: BenchParameters) -> None:
    pi = CascadedPIController(
        bench, PIGains(slip_bandwidth=40.0, current_bandwidth=400.0, slip_integral_ratio=0.5)
    )
    c7 = SlipDynamics(bench).current_gain
    assert pi.slip_proportional == pytest.approx(40.0 / c7, rel=1e-15)
    assert pi.slip_integral == pytest.approx(0.5 * 40.0 * 40.0 / c7, rel=1e-15)
    assert pi.current_proportional == pytest.approx(bench.armature_inductance * 400.0, rel=1e-15)
    assert pi.current_integral == pytest.approx(bench.armature_resistance * 400.0, rel=1e-15)


def test_pi_on_the_reference_returns_the_feedforward(
    bench: BenchParameters, references: dict
) -> None:
    point = reference_point(references["sinusoid"], 3210)
    out = CascadedPIController(bench).compute(
        Measurement(point.tire_speed, point.roller_speed, point.current), point
    )
    assert out.voltage == pytest.approx(point.voltage, rel=1e-12)
    assert out.current_reference == pytest.approx(point.current, rel=1e-12)


def test_pi_current_loop_is_first_order_at_its_bandwidth(
    bench: BenchParameters, references: dict
) -> None:
    """The PI zero cancels the armature pole R/L: i follows a step of i_ref as 1 − exp(−β·t).

    i_ref is stepped by 0.1 A through the reference's i_ad with V_ed left as
    it was, from equilibrium (i = i_ad, integrators at zero).  The armature is
    integrated exactly over each held period,
    i⁺ = i·e^{−RT/L} + (1 − e^{−RT/L})·(V − K_f·ω1)/R, with the speeds on the
    reference (s̃ = 0: only the current loop acts).
    """
    point = reference_point(references["constant"], 0)
    stepped = dataclasses.replace(point, current=point.current + 0.1)
    beta, period = 500.0, 1e-5
    pi = CascadedPIController(bench, PIGains(current_bandwidth=beta, control_period=period))
    r, ell, kf = bench.armature_resistance, bench.armature_inductance, bench.back_emf_constant
    decay = math.exp(-r * period / ell)
    current = point.current
    errors = []
    for _ in range(1000):
        out = pi.compute(Measurement(point.tire_speed, point.roller_speed, current), stepped)
        errors.append(out.current_reference - current)
        current = current * decay + (1.0 - decay) * (out.voltage - kf * point.tire_speed) / r
    t = np.arange(len(errors)) * period
    errors = np.asarray(errors)
    early = t <= 2e-3
    assert np.allclose(errors[early], 0.1 * np.exp(-beta * t[early]), rtol=5e-3)
    # Over 5 time constants the fitted rate stays within 1 % of β (observed 503 1/s): the
    # discrete forward-Euler integrator leaves a trace of the armature mode R/L ≈ 476 1/s.
    assert -np.polyfit(t, np.log(errors), 1)[0] == pytest.approx(beta, rel=0.01)


def test_pi_anti_windup_freezes_integrators_pushing_into_the_limit(
    bench: BenchParameters, references: dict
) -> None:
    point = reference_point(references["constant"], 0)
    period = 1e-3
    pi = CascadedPIController(bench, PIGains(voltage_limit=8.0, control_period=period))
    # Current far below the reference and slip above it: both loops ask for more voltage.
    w1 = (
        bench.roller_radius * point.roller_speed - (point.slip_velocity + 0.05)
    ) / bench.tire_radius
    starved = Measurement(w1, point.roller_speed, point.current - 1.0)
    for _ in range(20):
        out = pi.compute(starved, point)
        assert out.saturated and out.voltage == 8.0
    assert pi.current_integrator == 0.0 and pi.slip_integrator == 0.0
    # Slip below the reference while saturated high: the slip integrator may unwind.
    w1 = (
        bench.roller_radius * point.roller_speed - (point.slip_velocity - 0.05)
    ) / bench.tire_radius
    out = pi.compute(Measurement(w1, point.roller_speed, point.current - 1.0), point)
    assert out.saturated
    assert pi.slip_integrator == pytest.approx(pi.slip_integral * (-0.05) * period, rel=1e-9)
    assert pi.current_integrator == 0.0
    # Unsaturated: both integrate their error over one period.
    pi.reset()
    near = Measurement(point.tire_speed, point.roller_speed, point.current - 0.01)
    out = pi.compute(near, point)
    assert not out.saturated
    assert pi.current_integrator == pytest.approx(pi.current_integral * 0.01 * period, rel=1e-9)


def test_settling_time_of_an_exponential() -> None:
    """e = exp(−a·t): the last sample outside 2 % of the peak is the last with t < ln(50)/a."""
    a, period = 3.7, 1e-3
    t = np.arange(0, 3001) * period
    expected = math.ceil(math.log(50.0) / (a * period)) * period
    assert settling_time(t, np.exp(-a * t)) == pytest.approx(expected, abs=1e-12)
    assert settling_time(t, -2.0 * np.exp(-a * t)) == pytest.approx(expected, abs=1e-12)
    # Timed from the maneuver's start, not from the first sample.
    assert settling_time(t + 1.0, np.exp(-a * t), start_time=0.0) == pytest.approx(
        expected + 1.0, abs=1e-12
    )


def test_settling_time_of_an_oscillation_and_edge_cases() -> None:
    t = np.linspace(0.0, 10.0, 10001)
    ringing = np.exp(-t) * np.cos(2 * math.pi * t)
    ts = settling_time(t, ringing)
    outside = np.abs(ringing) > 0.02
    assert not np.any(outside[t >= ts]) and outside[np.flatnonzero(t < ts)[-1]]
    assert settling_time(t, np.sin(t)) == math.inf  # never settles within the run
    assert settling_time(t, np.zeros_like(t)) == 0.0
    with pytest.raises(ValueError, match="equal non-zero length"):
        settling_time(t, t[:-1])


def test_energy_balance_agrees_with_the_plant_integrator(
    bench: BenchParameters, bench_map: FrictionModel, references: dict
) -> None:
    """The §6 balance from the samples vs the plant's own RK4 quadrature (lugre_distributed,
    sinusoid).

    The motor-model source (K_m − K_f)·i·ω1 is the energy `bench` creates
    (K_f ≠ K_m): on this run it is ≈ 3.4× the electrical input.
    """
    ref = references["sinusoid"]
    controller = CascadedPIController(bench, friction_map=bench_map)
    result = run_closed_loop(
        bench,
        ref,
        controller,
        initial=initial_bench_state(ref, bench),
        plant_friction=make_friction_model(bench),
        steps=400,
        track_energy=True,
    )
    ours, plant = result.metrics.energy, result.plant_energy
    assert ours.electrical_input == pytest.approx(plant.electrical, rel=1e-5)
    assert ours.resistive_loss == pytest.approx(plant.resistive, rel=1e-5)
    assert ours.roller_load_work == pytest.approx(plant.roller_load, rel=1e-5)
    assert ours.motor_model_source == pytest.approx(plant.motor_created, rel=1e-5)
    assert ours.contact_dissipation == pytest.approx(plant.friction, rel=1e-3)
    assert ours.stored_change == pytest.approx(plant.stored_change, rel=1e-9)
    assert abs(ours.residual) < 1e-3 * ours.electrical_input
    k_ratio = bench.back_emf_constant / bench.torque_constant
    assert ours.motor_model_source == pytest.approx((1.0 - k_ratio) * ours.shaft_work, rel=1e-12)
    assert ours.motor_model_source > 3.0 * ours.electrical_input
    assert not result.metrics.motor_conservative
    assert any("not energy-conserving" in note for note in result.notes)
