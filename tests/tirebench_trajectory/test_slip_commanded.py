"""Slip-commanded maneuvers (docs/model.md §4): the roller run forward through the model."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tirebench_model.kinematics import slip_ratio
from tirebench_model.parameters import load_friction_preset
from tirebench_model.roller_load import roller_load_torque
from tirebench_trajectory.errors import DegenerateInversionError, TrajectoryError
from tirebench_trajectory.inverse_model import friction_demand
from tirebench_trajectory.profiles import ConstantProfile, CornerBlendedProfile, SinusoidProfile
from tirebench_trajectory.slip_commanded import SlipCommandedTrajectory

H = 1e-5


def test_slow_sweep_traces_the_quasi_static_curve(bench_trajectories) -> None:
    """μ_d(t) is μ_ss(λ_d(t)) at the roller's speed, with λ computed by the plant
    library's own slip-ratio definition from the tire and roller speeds."""
    sweep = bench_trajectories["slip_sweep"]
    t = np.linspace(0.0, sweep.duration, 501)
    s = sweep.sample(t)
    commanded = sweep.slip_profile.evaluate(t).value
    measured = slip_ratio(
        s.tire_speed, s.roller_speed, sweep.params.tire_radius, sweep.params.roller_radius
    )
    np.testing.assert_allclose(measured, commanded, rtol=0, atol=1e-14)
    np.testing.assert_allclose(
        s.friction_coefficient,
        sweep.friction_map.steady_map(s.slip_velocity, s.roller_speed),
        rtol=0,
        atol=1e-15,
    )
    # The sweep reaches λ = −0.12 and μ follows the rising branch monotonically.
    rising = (t > 1.3) & (t < 20.7)
    assert commanded.min() == pytest.approx(-0.12)
    assert np.all(np.diff(s.friction_coefficient[rising]) < 0.0)
    assert np.all(np.diff(commanded[rising]) < 0.0)


def test_roller_follows_its_equation(bench, bench_trajectories) -> None:
    """(4.17) holds along the solution, and a second integrator (LSODA, written
    here from docs/model.md §2) gives the same roller speed."""
    sweep = bench_trajectories["slip_sweep"]
    p = bench
    t = np.linspace(0.0, sweep.duration, 26)
    s = sweep.sample(t)
    mu, _, _ = friction_demand(
        p,
        s.roller_speed,
        s.roller_acceleration,
        s.roller_surface_jerk / p.roller_radius,
        s.roller_surface_snap / p.roller_radius,
    )
    np.testing.assert_allclose(mu, s.friction_coefficient, rtol=0, atol=1e-14)

    def rhs(time: float, y: np.ndarray) -> np.ndarray:
        ratio = float(sweep.slip_profile.evaluate(np.array([time])).value[0])
        v = p.roller_radius * y[0]
        slip = ratio * v / (1.0 + ratio) if ratio < 0.0 else ratio * v
        friction = float(sweep.friction_map.steady_map(slip, y[0]))
        load = float(roller_load_torque(p, y[0]))
        return np.array([-(friction * p.normal_load * p.roller_radius + load) / p.roller_inertia])

    other = solve_ivp(
        rhs,
        (0.0, sweep.duration),
        [8.0 / p.roller_radius],
        method="LSODA",
        rtol=1e-10,
        atol=1e-10,
        t_eval=t,
    )
    np.testing.assert_allclose(s.roller_speed, other.y[0], rtol=1e-7)


DERIVATIVE_PAIRS = [
    ("roller_surface_acceleration", "roller_surface_speed"),
    ("roller_surface_jerk", "roller_surface_acceleration"),
    ("roller_surface_snap", "roller_surface_jerk"),
    ("slip_velocity_rate", "slip_velocity"),
    ("slip_velocity_acceleration", "slip_velocity_rate"),
    ("friction_coefficient_rate", "friction_coefficient"),
    ("current_rate", "current"),
]


@pytest.mark.parametrize("derivative, quantity", DERIVATIVE_PAIRS)
def test_rates_match_finite_differences(bench_trajectories, derivative: str, quantity: str) -> None:
    steps = bench_trajectories["slip_steps"]
    # Through the 0.2 s transitions of the first two steps and one plateau.
    t = np.concatenate(
        (np.linspace(0.85, 1.35, 60), np.linspace(2.85, 3.35, 60), np.linspace(4.0, 4.5, 10))
    )
    exact = getattr(steps.sample(t), derivative)
    numeric = (getattr(steps.sample(t + H), quantity) - getattr(steps.sample(t - H), quantity)) / (
        2.0 * H
    )
    np.testing.assert_allclose(exact, numeric, rtol=0, atol=2e-6 * float(np.max(np.abs(exact))))


def test_slip_velocity_command_passes_through(bench) -> None:
    profile = SinusoidProfile(-0.2, 0.1, 0.5)
    trajectory = SlipCommandedTrajectory(profile, "slip_velocity", 8.0, 2.0, bench)
    t = np.linspace(0.0, 2.0, 21)
    s = trajectory.sample(t)
    d = profile.evaluate(t)
    np.testing.assert_array_equal(s.slip_velocity, d.value)
    np.testing.assert_array_equal(s.slip_velocity_rate, d.first)
    np.testing.assert_array_equal(s.slip_velocity_acceleration, d.second)


def test_roller_stopping_is_refused(bench) -> None:
    with pytest.raises(TrajectoryError, match=r"slows below v_min = 0.5 m/s at t = "):
        SlipCommandedTrajectory(
            ConstantProfile(0.5), "slip_velocity", 2.0, 10.0, bench, name="hard brake"
        )


def test_slip_ratio_out_of_range_is_refused(bench) -> None:
    profile = CornerBlendedProfile([0.5, 1.5], [0.0, -0.97])
    with pytest.raises(TrajectoryError, match=r"slip ratio is -0.9.*allowed is −λ_max = -0.95"):
        SlipCommandedTrajectory(profile, "slip_ratio", 8.0, 2.0, bench)
    with pytest.raises(TrajectoryError, match="slip quantity must be one of"):
        SlipCommandedTrajectory(profile, "slip", 8.0, 2.0, bench)


def test_lumped_map_is_refused(bench) -> None:
    lumped = load_friction_preset("cdw1999", model="lugre_lumped")
    with pytest.raises(DegenerateInversionError, match="jumps at s = 0"):
        SlipCommandedTrajectory(ConstantProfile(-0.01), "slip_ratio", 8.0, 1.0, bench, lumped)
