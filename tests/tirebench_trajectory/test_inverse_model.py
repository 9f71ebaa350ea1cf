"""The inverse model of docs/model.md §4 against closed forms, an independent root
finder, finite differences and the bench equations themselves."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tirebench_model.dynamics import BenchDynamics
from tirebench_model.friction import make_friction_model
from tirebench_model.friction.inversion import stable_branch_slip
from tirebench_model.parameters import load_friction_preset
from tirebench_trajectory.errors import (
    DegenerateInversionError,
    TrajectoryError,
    UnreachableFrictionError,
)
from tirebench_trajectory.friction_peaks import FrictionPeakTable, PeakCache
from tirebench_trajectory.inverse_model import InverseModelTrajectory
from tirebench_trajectory.profiles import ConstantProfile, SinusoidProfile, ramp_profile
from tirebench_trajectory.reference_samples import REFERENCE_FIELDS
from tirebench_trajectory.stable_branch import invert_steady_map

H = 1e-5


def test_cruise_matches_closed_form(bench) -> None:
    """Constant 8 m/s: μ_d = −C_ax·v²/F_n, i_ad = −μ_d·F_n·R1/K_m, V_ed = R·i + K_f·ω1."""
    p = bench
    trajectory = InverseModelTrajectory(ConstantProfile(8.0), 10.0, p)
    s = trajectory.sample([0.0, 5.0])
    mu = -p.load_coefficient * 64.0 / p.normal_load
    np.testing.assert_allclose(s.friction_coefficient, mu, rtol=1e-14)
    current = -mu * p.normal_load * p.tire_radius / p.torque_constant
    np.testing.assert_allclose(s.current, current, rtol=1e-14)
    assert s.current[0] == pytest.approx(
        0.7513, abs=1e-4
    )  # the thesis's i* ≈ 0.752 A (docs/model.md §6)
    tire_speed = (8.0 - s.slip_velocity) / p.tire_radius
    np.testing.assert_allclose(s.tire_speed, tire_speed, rtol=1e-15)
    np.testing.assert_allclose(
        s.voltage, p.armature_resistance * current + p.back_emf_constant * tire_speed, rtol=1e-14
    )
    for name in (
        "slip_velocity_rate",
        "slip_velocity_acceleration",
        "current_rate",
        "tire_acceleration",
        "friction_coefficient_rate",
        "roller_acceleration",
    ):
        np.testing.assert_allclose(getattr(s, name), 0.0, atol=1e-15, err_msg=name)
    # Traction: s < 0, μ < 0 (docs/model.md §1–§2 sign convention).
    assert np.all(s.slip_velocity < 0.0)


@pytest.mark.parametrize("name", ["ramp", "sinusoid", "braking_ramp"])
def test_slip_is_the_stable_branch_root(bench_trajectories, name: str) -> None:
    """s_d solves μ̂_ss(s_d, ω2d) = μ_d, lies between 0 and the peak, where the
    map rises, and agrees with the plant library's own scalar brentq inversion."""
    trajectory = bench_trajectories[name]
    t = np.linspace(0.0, trajectory.duration, 201)
    s = trajectory.sample(t)
    model = trajectory.friction_map
    np.testing.assert_allclose(
        model.steady_map(s.slip_velocity, s.roller_speed),
        s.friction_coefficient,
        rtol=0,
        atol=2e-15,
    )
    assert np.all(np.sign(s.slip_velocity) == np.sign(s.friction_coefficient))
    assert np.all(model.steady_map_partials(s.slip_velocity, s.roller_speed).d_slip > 0.0)
    for k in range(0, t.size, 20):
        independent = stable_branch_slip(
            model, float(s.friction_coefficient[k]), float(s.roller_speed[k])
        )
        assert independent.feasible
        assert s.slip_velocity[k] == pytest.approx(independent.slip_velocity, rel=1e-11, abs=1e-14)
        peak = independent.peak.slip_velocity
        assert abs(s.slip_velocity[k]) < abs(peak)


def _finite_difference(trajectory, t: np.ndarray, name: str, h: float = H) -> np.ndarray:
    ahead = getattr(trajectory.sample(t + h), name)
    behind = getattr(trajectory.sample(t - h), name)
    return (ahead - behind) / (2.0 * h)


def _away_from_slip_zero(trajectory, t: np.ndarray, h: float) -> np.ndarray:
    """Times whose ±h neighbourhood keeps one slip sign (the map is only C¹ at s = 0)."""
    signs = [np.sign(trajectory.sample(t + d).slip_velocity) for d in (-2 * h, 0.0, 2 * h)]
    return (signs[0] == signs[1]) & (signs[1] == signs[2])


# (analytic derivative, quantity it differentiates)
DERIVATIVE_PAIRS = [
    ("slip_velocity_rate", "slip_velocity"),
    ("slip_velocity_acceleration", "slip_velocity_rate"),
    ("current_rate", "current"),
    ("tire_acceleration", "tire_speed"),
    ("friction_coefficient_rate", "friction_coefficient"),
    ("roller_acceleration", "roller_speed"),
]


@pytest.mark.parametrize("name", ["ramp", "sinusoid"])
@pytest.mark.parametrize("derivative, quantity", DERIVATIVE_PAIRS)
def test_rates_match_finite_differences(
    bench_trajectories, name: str, derivative: str, quantity: str
) -> None:
    trajectory = bench_trajectories[name]
    # Dense in the ramp's corner blends, where the rates change fastest.
    t = np.unique(
        np.concatenate(
            (np.linspace(0.01, 9.99, 400), np.linspace(0.88, 1.12, 60), np.linspace(4.88, 5.12, 60))
        )
    )
    keep = _away_from_slip_zero(trajectory, t, H)
    if derivative in ("slip_velocity_acceleration", "current_rate"):
        # These carry s̈_d: they jump where s_d crosses zero (docs/model.md §4).
        t = t[keep]
    exact = getattr(trajectory.sample(t), derivative)
    numeric = _finite_difference(trajectory, t, quantity)
    scale = float(np.max(np.abs(exact)))
    np.testing.assert_allclose(exact, numeric, rtol=0, atol=2e-6 * scale)


@pytest.mark.parametrize("name", ["ramp", "sinusoid"])
def test_second_slip_derivative_matches_second_difference(bench_trajectories, name: str) -> None:
    """s̈_d against (s(t+h) − 2s(t) + s(t−h))/h² of the computed s_d itself."""
    trajectory = bench_trajectories[name]
    h = 1e-4
    t = np.linspace(0.01, 9.99, 300)
    t = t[_away_from_slip_zero(trajectory, t, h)]
    s = [trajectory.sample(t + d).slip_velocity for d in (-h, 0.0, h)]
    numeric = (s[2] - 2.0 * s[1] + s[0]) / h**2
    exact = trajectory.sample(t).slip_velocity_acceleration
    np.testing.assert_allclose(exact, numeric, rtol=0, atol=1e-4 * float(np.max(np.abs(exact))))


@pytest.mark.parametrize("name", ["ramp", "sinusoid", "braking_ramp"])
def test_references_solve_the_bench_equations(bench, bench_trajectories, name: str) -> None:
    """Put the bench on the reference state with V = V_ed and a plant whose μ is
    the controller's map: its derivatives (docs/model.md §2, evaluated by the plant
    library) are the reference's own rates."""
    trajectory = bench_trajectories[name]
    dynamics = BenchDynamics(bench, trajectory.friction_map, stateless_friction=True)
    s = trajectory.sample(np.linspace(0.0, trajectory.duration, 97))
    for k in range(len(s)):
        di, dw1, dw2, _, mu = dynamics.derivatives(
            s.current[k], s.tire_speed[k], s.roller_speed[k], 0.0, s.voltage[k], 0.0
        )
        assert mu == pytest.approx(s.friction_coefficient[k], abs=1e-14)
        assert dw2 == pytest.approx(s.roller_acceleration[k], abs=1e-10)
        assert dw1 == pytest.approx(s.tire_acceleration[k], abs=1e-9)
        assert di == pytest.approx(s.current_rate[k], abs=1e-8)


def test_block_evaluation_equals_step_by_step(bench_trajectories) -> None:
    """A node may evaluate its lookahead in blocks: the numbers are bit-identical."""
    for name, steps in (("ramp", range(880, 1130, 25)), ("sinusoid", range(1820, 1850, 3))):
        trajectory = bench_trajectories[name]
        first, last = min(steps), max(steps)
        block = trajectory.sample_steps(1e-3, first, last - first + 1)
        for k in steps:
            one = trajectory.sample_step(k, 1e-3)
            for field in REFERENCE_FIELDS:
                assert getattr(one, field)[0] == getattr(block, field)[k - first], (name, k, field)


def test_step_grid(bench_trajectories) -> None:
    trajectory = bench_trajectories["ramp"]
    assert trajectory.step_count(1e-3) == 10001
    times = trajectory.step_times(1e-3)
    assert times[-1] == 10.0 and times[1234] == 1234 * 1e-3
    assert trajectory.step_count(3e-3) == 3334  # last sample at 9.999 s ≤ duration
    with pytest.raises(TrajectoryError, match="asked for 5 steps from 9999"):
        trajectory.step_times(1e-3, 9999, 5)


def test_times_outside_the_maneuver_are_refused(bench_trajectories) -> None:
    with pytest.raises(TrajectoryError, match=r"defined for t in \[0, 10\] s"):
        bench_trajectories["ramp"].sample([10.5])
    # Rounding at the end of the grid is absorbed.
    assert len(bench_trajectories["ramp"].sample([10.0 + 1e-12])) == 1


def test_speed_below_v_min_is_refused(bench) -> None:
    # 1 + 0.6·sin(2π·0.2·t) first drops below 0.5 m/s at t = (π + asin(5/6))/(0.4π) ≈ 3.284 s.
    first = (math.pi + math.asin(0.5 / 0.6)) / (0.4 * math.pi)
    with pytest.raises(TrajectoryError) as caught:
        InverseModelTrajectory(SinusoidProfile(1.0, 0.6, 0.2), 10.0, bench)
    text = str(caught.value)
    assert "below v_min = 0.5 m/s" in text
    reported = float(text.split("at t = ")[1].split(" s")[0])
    assert reported == pytest.approx(first, abs=1.1e-3)  # the first 1 ms probe past the crossing


def test_demand_beyond_the_peak_is_unreachable(bench) -> None:
    """A 20 m/s² ramp needs |μ_d| ≈ 1.4 > peak ≈ 0.6 while it accelerates."""
    trajectory = InverseModelTrajectory(
        ramp_profile(4.0, 8.0, 20.0, 1.0), 3.0, bench, name="violent"
    )
    evaluation = trajectory.evaluate([0.5, 1.1])
    assert evaluation.reachable.tolist() == [True, False]
    assert math.isnan(evaluation.samples.slip_velocity[1]) and math.isnan(
        evaluation.samples.voltage[1]
    )
    with pytest.raises(
        UnreachableFrictionError, match=r"at t = 1.1 s the friction demand μ_d = -1.4"
    ):
        trajectory.sample([0.5, 1.1])


def test_lumped_map_is_degenerate(thesis, bench) -> None:
    with pytest.raises(DegenerateInversionError, match=r"jumps at s = 0 from −0.9 to \+0.9"):
        InverseModelTrajectory(ConstantProfile(2.0), 1.0, thesis).sample([0.0])
    # The bench with the thesis's lumped map as the controller's map: same verdict.
    lumped = load_friction_preset("cdw1999", model="lugre_lumped")
    with pytest.raises(DegenerateInversionError, match="lugre_lumped"):
        InverseModelTrajectory(ConstantProfile(8.0), 1.0, bench, lumped).sample([0.0])


@pytest.mark.parametrize("preset", ["burckhardt_dry_asphalt", "magic_formula_wet", "cdw2003"])
def test_other_controller_maps_invert(bench, preset: str) -> None:
    """Any smooth map of §3 may be the controller's: the root and the rates hold."""
    friction = load_friction_preset(preset)
    trajectory = InverseModelTrajectory(ramp_profile(4.0, 8.0, 1.0, 1.0), 6.0, bench, friction)
    assert trajectory.friction_map.name == friction.model
    t = np.linspace(0.05, 5.95, 120)
    s = trajectory.sample(t)
    np.testing.assert_allclose(
        trajectory.friction_map.steady_map(s.slip_velocity, s.roller_speed),
        s.friction_coefficient,
        atol=2e-15,
    )
    numeric = _finite_difference(trajectory, t, "slip_velocity")
    np.testing.assert_allclose(
        s.slip_velocity_rate, numeric, atol=2e-6 * np.max(np.abs(s.slip_velocity_rate))
    )


def test_peak_table_against_exact_peaks(bench) -> None:
    model = make_friction_model(bench)
    # 2.5–5 m/s spans the braking peak's kink (it reaches the locked wheel below ≈ 3.5 m/s).
    table = FrictionPeakTable(model, bench.roller_radius, (2.5 / 0.36, 5.0 / 0.36))
    speeds = np.linspace(2.51, 4.99, 13) / 0.36
    for direction in (-1, 1):
        approx = table.lookup(speeds, np.full(speeds.size, direction))
        exact = [model.peak(w, direction) for w in speeds]
        # Linear interpolation over 0.05 m/s of a smooth-by-pieces peak.
        np.testing.assert_allclose(
            approx.friction_coefficient, [e.friction_coefficient for e in exact], atol=2e-5
        )
    # Off the grid the table answers with the exact peak.
    assert (
        table.lookup([20.0 / 0.36], [-1]).friction_coefficient[0]
        == model.peak(20.0 / 0.36, -1).friction_coefficient
    )


def test_table_and_exact_peaks_give_the_same_root(bench) -> None:
    """The interpolated bracket end never changes the root, even right at the peak."""
    model = make_friction_model(bench)
    speeds = np.linspace(4.0, 8.0, 40) / 0.36
    peaks = [model.peak(w, -1) for w in speeds]
    # Demands from small to 99.9999 % of the peak.
    fraction = np.linspace(0.05, 0.999999, speeds.size)
    demand = np.array([f * p.friction_coefficient for f, p in zip(fraction, peaks, strict=True)])
    table = invert_steady_map(
        model, speeds, demand, FrictionPeakTable(model, 0.36, (speeds[0], speeds[-1]))
    )
    exact = invert_steady_map(model, speeds, demand, PeakCache(model))
    assert np.all(table.reachable) and np.all(exact.reachable)
    np.testing.assert_allclose(table.slip_velocity, exact.slip_velocity, rtol=1e-12, atol=1e-15)
    # Just beyond the exact peak: unreachable either way.
    beyond = invert_steady_map(
        model, speeds[:3], np.array([p.friction_coefficient * 1.000001 for p in peaks[:3]])
    )
    assert not np.any(beyond.reachable)
