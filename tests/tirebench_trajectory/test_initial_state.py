"""The start of a run (docs/model.md §4): steady rolling, cold, speed offset."""

from __future__ import annotations

import numpy as np
import pytest

from tirebench_model.simulator import BenchSimulator
from tirebench_trajectory.initial_state import StartCondition, initial_bench_state


def test_steady_start_is_the_reference_and_stays_on_it(bench, bench_trajectories) -> None:
    """The plant, reset to the steady start with its own (dynamic) friction model,
    holds the cruise: after 1 s of V_ed it is still on the reference."""
    trajectory = bench_trajectories["constant"]
    reference = trajectory.sample([0.0])
    start = initial_bench_state(trajectory, bench)
    assert start.mode == "steady" and start.friction_at_steady_state
    assert (start.current, start.tire_speed, start.roller_speed) == (
        reference.current[0],
        reference.tire_speed[0],
        reference.roller_speed[0],
    )
    assert start.slip_velocity == pytest.approx(reference.slip_velocity[0], abs=1e-15)
    simulator = BenchSimulator(bench)
    simulator.reset(
        current=start.current,
        tire_speed=start.tire_speed,
        roller_speed=start.roller_speed,
        friction_state=start.friction_state,
    )
    for _ in range(1000):
        simulator.step(float(reference.voltage[0]), 1e-3)
    state = simulator.state
    # The distributed plant (N = 50 cells) differs from the closed-form map by
    # ≈ 0.3 % in μ (docs/model.md §3), so the steady slip differs slightly.
    assert state.roller_surface_speed == pytest.approx(8.0, abs=2e-3)
    assert state.current == pytest.approx(reference.current[0], rel=1e-5)
    assert state.slip_velocity == pytest.approx(reference.slip_velocity[0], rel=0.02)


def test_cold_start_has_the_impulsive_friction(bench, bench_trajectories) -> None:
    """z = 0 ⇒ μ(0) = (σ1 + σ2)·s_d(0) ≈ −1.2 at 8 m/s on bench (docs/model.md §4).

    In the plant's discretisation the patch integral of dz/dt = s is the
    trapezoid weight sum of the cells j = 1…N, 1 − 1/(2N) (node 0 is the
    leading edge, z_0 = 0), so there μ(0) = (σ1·Σw + σ2)·s_d(0).
    """
    trajectory = bench_trajectories["constant"]
    start = initial_bench_state(trajectory, bench, cold=True)
    assert start.mode == "cold" and not start.friction_at_steady_state
    assert (
        start.current == 0.0
        and start.friction_state.shape == (50,)
        and not start.friction_state.any()
    )
    simulator = BenchSimulator(bench)
    simulator.reset(
        current=start.current,
        tire_speed=start.tire_speed,
        roller_speed=start.roller_speed,
        friction_state=start.friction_state,
    )
    lugre = bench.friction.lugre
    weight_sum = 1.0 - 1.0 / (2 * lugre.cell_count)
    expected = (lugre.bristle_damping * weight_sum + lugre.viscous_friction) * start.slip_velocity
    assert simulator.state.friction_coefficient == pytest.approx(expected, rel=1e-12)
    continuum = (lugre.bristle_damping + lugre.viscous_friction) * start.slip_velocity
    assert continuum == pytest.approx(-1.22, abs=0.01)
    # A stateless plant has no friction state to zero.
    assert initial_bench_state(
        trajectory, bench, cold=True, friction_state_size=0
    ).friction_state.shape == (0,)


def test_speed_offset(bench, bench_trajectories) -> None:
    trajectory = bench_trajectories["ramp"]
    reference = trajectory.sample([0.0])
    shifted = initial_bench_state(trajectory, bench, StartCondition(speed_offset=0.5))
    assert bench.roller_radius * shifted.roller_speed == pytest.approx(4.5, rel=1e-14)
    assert shifted.slip_velocity == pytest.approx(reference.slip_velocity[0], abs=1e-14)
    alone = initial_bench_state(
        trajectory, bench, StartCondition(speed_offset=0.5, tire_follows_offset=False)
    )
    assert alone.tire_speed == reference.tire_speed[0]
    assert alone.slip_velocity == pytest.approx(reference.slip_velocity[0] + 0.5, abs=1e-14)


def test_from_a_maneuver_and_into_the_plant_record(bench, bench_maneuvers) -> None:
    start = initial_bench_state(bench_maneuvers["sinusoid"], bench)
    record = start.as_initial_state()
    assert (record.current, record.tire_speed, record.roller_speed, record.friction_state) == (
        start.current,
        start.tire_speed,
        start.roller_speed,
        None,
    )
    assert bench.roller_radius * start.roller_speed == pytest.approx(6.0, abs=1e-14)


def test_bad_start_conditions() -> None:
    with pytest.raises(ValueError, match="start mode must be one of steady, cold"):
        StartCondition(mode="warm")
    with pytest.raises(ValueError, match="speed_offset must be a finite"):
        StartCondition(speed_offset=float("nan"))
    assert np.isfinite(StartCondition().speed_offset)
