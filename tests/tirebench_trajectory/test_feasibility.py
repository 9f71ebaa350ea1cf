"""Feasibility reports (issue 4, docs/model.md §4 and §7 expected findings)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from tirebench_trajectory.feasibility import (
    FeasibilityReport,
    InfeasibleManeuverError,
    check_feasibility,
    require_feasible,
)
from tirebench_trajectory.inverse_model import InverseModelTrajectory
from tirebench_trajectory.profiles import ramp_profile
from tirebench_trajectory.reference_trajectory import ReferenceTrajectory


@pytest.fixture(scope="module")
def bench_reports(
    bench_trajectories: dict[str, ReferenceTrajectory],
) -> dict[str, FeasibilityReport]:
    return {
        name: check_feasibility(t, include_consistency=False)
        for name, t in bench_trajectories.items()
    }


def test_bench_presets_are_feasible(bench_reports) -> None:
    for name, report in bench_reports.items():
        assert report.feasible, report.format()
        assert report.tightest_margin > 0.1, name
        assert {c.name for c in report.limits} == {"friction", "voltage", "current"}


def test_report_numbers_are_the_worst_samples(bench_trajectories, bench_reports) -> None:
    """Worst margin and its time, recomputed from the samples themselves."""
    trajectory = bench_trajectories["sinusoid"]
    report = bench_reports["sinusoid"]
    s = trajectory.sample_steps(1e-3)
    p = trajectory.params
    voltage = report.limit("voltage")
    k = int(np.argmax(np.abs(s.voltage)))
    assert voltage.worst_time == s.time[k]
    assert voltage.worst_margin == pytest.approx(p.supply_voltage - abs(s.voltage[k]), rel=1e-12)
    current = report.limit("current")
    k = int(np.argmax(np.abs(s.current)))
    assert current.worst_time == s.time[k]
    assert current.worst_relative_margin == pytest.approx(
        1.0 - abs(s.current[k]) / p.current_limit, rel=1e-12
    )
    assert report.tightest_margin == min(c.worst_relative_margin for c in report.limits)
    # The friction worst sample is re-evaluated with the exact peak.
    friction = report.limit("friction")
    k = int(np.flatnonzero(s.time == friction.worst_time)[0])
    direction = -1 if s.friction_coefficient[k] < 0 else 1
    exact = abs(
        trajectory.friction_map.peak(float(s.roller_speed[k]), direction).friction_coefficient
    )
    assert friction.worst_limit == exact
    assert friction.worst_demand == abs(s.friction_coefficient[k])


def test_bench_reports_the_non_conservative_motor(bench, bench_trajectories, bench_reports) -> None:
    """docs/model.md §4: at 8 m/s ≈ 47 W of shaft power (K_m·i·ω1) from ≈ 5 W of electrical input
    (V·i)."""
    finding = bench_reports["constant"].finding("motor_not_conservative")
    assert finding is not None and finding.severity == "warning"
    p = bench
    s = bench_trajectories["constant"].sample([0.0])
    current = p.load_coefficient * 64.0 * p.tire_radius / p.torque_constant
    tire_speed = (8.0 - s.slip_velocity[0]) / p.tire_radius
    voltage = p.armature_resistance * current + p.back_emf_constant * tire_speed
    assert finding.values["shaft_power"] == pytest.approx(
        p.torque_constant * current * tire_speed, rel=1e-12
    )
    assert finding.values["electrical_power"] == pytest.approx(voltage * current, rel=1e-12)
    assert finding.values["shaft_power"] == pytest.approx(47.5, abs=0.1)
    assert finding.values["electrical_power"] == pytest.approx(5.41, abs=0.01)


def test_thesis_cruise_is_infeasible_and_degenerate(thesis, bench_maneuvers) -> None:
    """docs/model.md §7: |μ_d| = C_ax·v²/F_n ≈ 2.24 > μ_s = 0.9, and the lumped map is
    degenerate.
    """
    trajectory = bench_maneuvers["constant"].trajectory(thesis)
    report = check_feasibility(trajectory)
    assert not report.feasible and report.degenerate
    friction = report.limit("friction")
    assert friction.enforced and friction.violated_samples == 10001
    assert friction.worst_demand == pytest.approx(1.5 * 64.0 / 42.92, rel=1e-12)
    assert friction.worst_demand == pytest.approx(2.24, abs=0.005)
    assert friction.worst_limit == pytest.approx(0.9, abs=1e-5)  # μ_s (+ σ2·0⁺)
    assert not report.limit("voltage").evaluated and not report.limit("current").evaluated
    degenerate = report.finding("degenerate_slip_inversion")
    assert degenerate is not None and degenerate.severity == "error"
    assert "s_d = 0" in degenerate.message and "lugre_distributed" in degenerate.message
    # The parameter set's own findings come along (σ2 < 0 kept from the thesis).
    assert report.finding("negative_viscous_friction") is not None
    with pytest.raises(InfeasibleManeuverError) as caught:
        require_feasible(trajectory)
    assert caught.value.report.degenerate
    assert "INFEASIBLE" in str(caught.value) and "2.237" in str(caught.value)


def test_physical_motor_cruise_is_voltage_limited(physical_motor, bench_maneuvers) -> None:
    """docs/model.md §7: with K_f = K_m the 8 m/s cruise needs ≈ 70 V = R·i + K_m·ω1."""
    p = physical_motor
    report = check_feasibility(bench_maneuvers["constant"].trajectory(p), include_consistency=False)
    assert not report.feasible
    voltage = report.limit("voltage")
    assert voltage.violated_samples == 10001
    # Closed form at the cruise: i = C_ax·v²·R1/K_m, ω1 = (v − s_d)/R1, s_d = −0.24741 m/s.
    current = p.load_coefficient * 64.0 * p.tire_radius / p.torque_constant
    needed = p.armature_resistance * current + p.back_emf_constant * (8.0 + 0.24741) / p.tire_radius
    assert voltage.worst_demand == pytest.approx(needed, abs=1e-3)
    assert voltage.worst_demand == pytest.approx(70.4, abs=0.1)
    assert report.limit("friction").holds and report.limit("current").holds


def test_physical_motor_presets_are_feasible(physical_motor, physical_motor_maneuvers) -> None:
    for name, maneuver in physical_motor_maneuvers.items():
        report = check_feasibility(maneuver.trajectory(physical_motor), include_consistency=False)
        assert report.feasible, report.format()
        # The supply is what limits this bench.
        tightest = min(report.limits, key=lambda c: c.worst_relative_margin)
        assert tightest.name == "voltage", name
        assert report.finding("motor_not_conservative") is None


def test_friction_violation_window(bench) -> None:
    """A 4 → 8 m/s ramp at 20 m/s² needs |μ_d| > peak only while it accelerates:
    from inside the first corner blend to inside the second."""
    trajectory = InverseModelTrajectory(
        ramp_profile(4.0, 8.0, 20.0, 1.0, blend_time=0.1), 2.0, bench, name="violent"
    )
    report = check_feasibility(trajectory, include_consistency=False)
    friction = report.limit("friction")
    assert not report.feasible and not friction.holds
    assert 0.95 <= friction.first_violation_time <= 1.05
    assert 1.15 <= friction.last_violation_time <= 1.25
    # Current and voltage are evaluated where a slip reference exists and say so.
    assert (
        report.limit("current").evaluated
        and "have no slip reference" in report.limit("current").note
    )


def test_zero_crossings_of_the_slip(bench_trajectories, bench_reports) -> None:
    """s_d crosses zero where μ_d does: I2·v̇_d/R2 = −R2·C_ax·v_d², solved here
    from the sinusoid's closed form; V_ed jumps there by ~3e-4 V (docs/model.md §4)."""
    p = bench_trajectories["sinusoid"].params
    omega = 2 * math.pi * 0.2

    def demand(t: float) -> float:
        v, a = 6 + 2 * math.sin(omega * t), 2 * omega * math.cos(omega * t)
        return p.roller_inertia * a / p.roller_radius + p.roller_radius * p.load_coefficient * v * v

    grid = np.linspace(0.0, 10.0, 1001)
    values = np.array([demand(t) for t in grid])
    expected = [
        brentq(demand, grid[k], grid[k + 1]) for k in np.flatnonzero(values[:-1] * values[1:] < 0)
    ]
    finding = bench_reports["sinusoid"].finding("slip_zero_crossings")
    assert finding is not None and finding.values["count"] == len(expected) == 4
    listed = [float(x) for x in finding.message.split("at t = ")[1].split(" s;")[0].split(", ")]
    np.testing.assert_allclose(listed, expected, atol=1e-3)
    assert 1e-5 < finding.values["largest_voltage_jump"] < 1e-3
    assert bench_reports["constant"].finding("slip_zero_crossings") is None


def test_slip_commanded_friction_limit_is_reported_not_enforced(bench_reports) -> None:
    friction = bench_reports["slip_sweep"].limit("friction")
    assert not friction.enforced and "slip-commanded" in friction.note


def test_report_as_plain_data(thesis, bench_maneuvers) -> None:
    report = check_feasibility(
        bench_maneuvers["constant"].trajectory(thesis), include_consistency=False
    )
    data = json.loads(json.dumps(report.as_dict(), allow_nan=False))
    assert data["feasible"] is False and data["tightest_margin"] is None
    assert data["limits"][1]["evaluated"] is False and data["limits"][1]["worst_margin"] is None
