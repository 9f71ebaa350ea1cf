"""The real-time fixed-step integrator against the adaptive reference (scipy DOP853, rtol 1e-10).

Stated tolerance: on a 10 s open-loop run through traction and braking the
fixed-step plant (RK4, θ = 0.25, ν = 1; 2 sub-steps per 1 ms on `bench`)
stays within 1e-5 of each signal's range of the adaptive one (measured:
≤ 2e-6 of the range).  The exception is ``lugre_lumped``: its right-hand side
is not smooth at s = 0 (|s|, and g(s) with α = ½ has an unbounded slope), so
RK4 loses its order whenever the slip crosses zero inside a sub-step; it stays
within 1e-3 (measured 3e-4).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tirebench_model.friction import make_friction_model
from tirebench_model.operating_point import operating_point
from tirebench_model.parameters import BenchParameters, load_friction_preset
from tirebench_model.simulation import InitialState, simulate_open_loop
from tirebench_model.simulator import BenchSimulator

SIGNALS = ("current", "tire_speed", "roller_speed", "slip_velocity", "friction_coefficient")


def _profile(t: float) -> float:
    # from the 8 m/s cruise (7.2 V) down to -14 V and up to 24 V: deep traction, then braking
    return 5.0 + 16.0 * math.sin(2.0 * math.pi * 0.3 * t) + 3.0 * math.sin(2.0 * math.pi * 2.3 * t)


def _compare(
    params: BenchParameters, model_name: str | None, preset: str, duration: float
) -> dict[str, float]:
    model = make_friction_model(
        params, load_friction_preset(preset, **({"model": model_name} if model_name else {}))
    )
    point = operating_point(params, 8.0, friction_model=model)
    initial = InitialState(point.current, point.tire_speed, point.roller_speed)
    runs = {
        integrator: simulate_open_loop(
            params,
            _profile,
            duration,
            initial=initial,
            friction_model=model,
            integrator=integrator,
            track_energy=False,
        )
        for integrator in ("fixed_step", "adaptive")
    }
    fixed, reference = runs["fixed_step"], runs["adaptive"]
    # traction (μ < 0: the tire drives the roller) and braking (μ > 0)
    assert (
        reference.friction_coefficient.min() < -0.3 and reference.friction_coefficient.max() > 0.15
    )
    np.testing.assert_array_equal(fixed.voltage_applied, reference.voltage_applied)
    return {
        name: float(
            np.max(np.abs(fixed.series[name] - reference.series[name]))
            / np.ptp(reference.series[name])
        )
        for name in SIGNALS
    }


@pytest.mark.slow
def test_fixed_step_matches_adaptive_on_a_10_s_run(bench: BenchParameters) -> None:
    deviation = _compare(bench, None, "cdw1999", 10.0)
    for name, value in deviation.items():
        assert value < 1e-5, (name, deviation)


@pytest.mark.parametrize(
    ("preset", "model_name", "tolerance"),
    [
        ("cdw1999", "lugre_lumped", 1e-3),
        ("cdw2003", "lugre_lumped_rolling", 1e-5),
        ("burckhardt_dry_asphalt", None, 1e-5),
        ("magic_formula_dry", None, 1e-5),
    ],
)
def test_fixed_step_matches_adaptive_for_every_model(
    bench: BenchParameters, preset: str, model_name: str | None, tolerance: float
) -> None:
    deviation = _compare(bench, model_name, preset, 2.5)
    for name, value in deviation.items():
        assert value < tolerance, (name, deviation)


def test_substeps_follow_the_stiffness_and_courant_rules(bench: BenchParameters) -> None:
    sim = BenchSimulator(bench)
    point = operating_point(bench, 8.0)
    sim.reset(current=point.current, tire_speed=point.tire_speed, roller_speed=point.roller_speed)
    # slip damping c3·(σ1 + σ2) ≈ 492 1/s dominates R/L ≈ 476 1/s: h ≤ 0.25/492 s → 2 sub-steps per
    # ms
    assert sim.substep_count(1e-3) == 2
    fastest, transport = sim.dynamics.stiffness_rates(point.tire_speed, point.roller_speed)
    c3 = bench.normal_load * (
        bench.roller_radius**2 / bench.roller_inertia
        + bench.tire_radius**2 / bench.tire_axis_inertia
    )
    assert fastest == pytest.approx(c3 * (4.9487 + 0.0018), rel=1e-12)
    assert transport == pytest.approx(bench.tire_radius * point.tire_speed / (0.25 / 50), rel=1e-12)
    # at a 25 m/s tire surface speed the Courant number limits: R1|ω1|·h/Δζ ≤ 1 → 5 sub-steps
    sim.reset(tire_speed=25.0 / bench.tire_radius, roller_speed=25.0 / bench.roller_radius)
    assert sim.substep_count(1e-3) == 5
