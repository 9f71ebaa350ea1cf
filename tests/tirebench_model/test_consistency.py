"""Consistency reports: the findings of docs/model.md §4 and §7 for the shipped sets."""

from __future__ import annotations

import pytest

from tirebench_model.consistency import consistency_report
from tirebench_model.operating_point import operating_point, speed_limit
from tirebench_model.parameters import BenchParameters


def test_bench_cruise_matches_the_thesis_current_and_reports_the_motor(
    bench: BenchParameters,
) -> None:
    point = operating_point(bench, 8.0)
    # docs/model.md §6/§7: i* ≈ 0.752 A at the 8 m/s cruise; i = C_ax·v²·R1/K_m exactly
    assert point.current == pytest.approx(0.09 * 64.0 * 0.12 / 0.92, rel=1e-12)
    assert point.current == pytest.approx(0.752, abs=1e-3)
    assert point.shaft_power == pytest.approx(47.0, abs=1.0)  # ≈ 47 W shaft power ...
    assert point.electrical_power == pytest.approx(5.4, abs=0.1)  # ... from ≈ 5 W electrical input
    assert point.motor_created_power == pytest.approx(
        point.shaft_power - point.back_emf_power, rel=1e-12
    )
    report = consistency_report(bench)
    assert "motor_not_conservative" in report.codes
    text = report.format()
    assert "not energy-conserving" in text and "47.51 W" in text and "5.409 W" in text
    assert report.finding("cruise_friction").severity == "info"


def test_thesis_set_inconsistencies_are_reported(thesis: BenchParameters) -> None:
    report = consistency_report(thesis)
    codes = report.codes
    for code in (
        "motor_not_conservative",
        "cruise_friction_infeasible",
        "degenerate_slip_inversion",
        "negative_viscous_friction",
    ):
        assert code in codes
    infeasible = report.finding("cruise_friction_infeasible")
    assert infeasible.severity == "error"
    # |μ_d| = C_ax·v²/F_n ≈ 2.2 > μ_s = 0.9
    assert infeasible.values["friction_needed"] == pytest.approx(1.5 * 64.0 / 42.92, rel=1e-12)
    assert infeasible.values["friction_peak"] == pytest.approx(0.9, abs=1e-6)


def test_physical_motor_set_reports_the_supply_limit(physical_motor: BenchParameters) -> None:
    point = operating_point(physical_motor, 8.0)
    assert point.voltage == pytest.approx(70.0, abs=1.0)  # the 8 m/s cruise needs ≈ 70 V
    assert point.electrical_power == pytest.approx(
        point.shaft_power + point.resistive_power, rel=1e-12
    )
    cruise, reason = speed_limit(physical_motor)
    assert reason == "supply_voltage" and cruise == pytest.approx(3.0, abs=0.05)
    accelerating, reason = speed_limit(physical_motor, roller_surface_acceleration=1.0)
    assert reason == "supply_voltage" and accelerating == pytest.approx(2.4, abs=0.05)
    # at the limit the quasi-steady voltage is the supply voltage
    assert operating_point(physical_motor, cruise).voltage == pytest.approx(
        physical_motor.supply_voltage, rel=1e-8
    )
    report = consistency_report(physical_motor)
    assert "motor_conservative" in report.codes
    assert report.finding("cruise_supply").severity == "error"
    assert report.finding("speed_limit").severity == "warning"
