"""The test-procedure presets: loadable, described, feasible; the calibration profiles and
configurations."""

from __future__ import annotations

import re

import pytest

from tirebench_identification.procedures import (
    CLAMP_INERTIA_FACTOR,
    CalibrationProcedure,
    ProcedureError,
    calibration_kind,
    calibration_procedures,
)
from tirebench_trajectory.feasibility import check_feasibility


def _runs_for(description: str) -> float:
    match = re.search(r"Runs ([0-9.]+) s", description)
    assert match, f"description does not say how long it runs: {description!r}"
    return float(match.group(1))


def test_identification_procedures_say_what_they_need_and_how_long_they_run(procedures):
    assert {
        "sweep_traction_from_4",
        "sweep_traction_from_8",
        "slip_plateaus_from_8",
        "slip_oscillation_from_8",
        "slip_steps_and_reversals",
        "stribeck_run_ups_from_2",
    } <= set(procedures)
    for name, maneuver in procedures.items():
        assert maneuver.command == "slip_ratio", name
        assert "Needs:" in maneuver.description, name
        assert _runs_for(maneuver.description) == pytest.approx(maneuver.duration), name


@pytest.mark.parametrize(
    "name",
    [
        "sweep_traction_from_4",
        "slip_plateaus_from_8",
        "slip_steps_and_reversals",
        "stribeck_run_ups_from_2",
    ],
)
def test_identification_procedures_are_feasible_on_bench(name, procedures, nominal):
    """The trajectory node refuses an infeasible maneuver at start: every preset must pass its
    check."""
    report = check_feasibility(procedures[name].trajectory(nominal))
    assert report.feasible, report.format()


def test_calibration_procedures_are_described_and_consistent(nominal):
    procedures = calibration_procedures()
    assert {calibration_kind(name) for name in procedures} == {
        "locked_rotor",
        "free_spin",
        "coast_down",
    }
    for name, procedure in procedures.items():
        assert "Needs:" in procedure.description and _runs_for(
            procedure.description
        ) == pytest.approx(procedure.duration)
        assert procedure.max_abs_voltage() <= nominal.supply_voltage, name


def test_configurations_emulate_the_bench_setup(nominal):
    procedures = calibration_procedures()
    clamped = procedures["locked_rotor"].configured_bench(nominal)
    assert clamped.tire_axis_inertia == pytest.approx(
        CLAMP_INERTIA_FACTOR * nominal.tire_axis_inertia
    )
    assert procedures["free_spin"].configured_bench(nominal).normal_load < 1e-6
    assert procedures["coast_down"].configured_bench(nominal) is nominal
    profile = procedures["locked_rotor"]
    assert [profile.voltage(t) for t in (0.0, 0.1, 0.39, 0.4, 1.85)] == [0.0, 4.0, 4.0, 8.0, 0.0]


def test_bad_calibration_files_name_the_problem(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(
        "procedures:\n  x:\n    configuration: upside_down\n    duration: 1\n"
        "    voltage: {times: [0.0], values: [1.0]}\n",
        encoding="utf-8",
    )
    with pytest.raises(ProcedureError, match="configuration must be one of"):
        calibration_procedures(path)
    path.write_text(
        "procedures:\n  x:\n    configuration: contact\n    duration: 1\n    voltage: {times: "
        "[0.5, 0.2], "
        "values: [1.0, 2.0]}\n",
        encoding="utf-8",
    )
    with pytest.raises(ProcedureError, match="times must increase"):
        calibration_procedures(path)
    with pytest.raises(ProcedureError, match="initial roller speed needs the tire on the roller"):
        CalibrationProcedure("y", "", "tire_lifted", 1.0, (0.0,), (1.0,), initial_roller_speed=2.0)
