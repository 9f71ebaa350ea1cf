"""``tirebench check``: exit status and the report it prints."""

from __future__ import annotations

import json

import pytest

from tirebench_trajectory.check_cli import main


def test_bench_ramp_is_feasible(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["ramp", "--params", "bench", "--no-consistency"]) == 0
    out = capsys.readouterr().out
    assert "maneuver 'ramp' on parameter set 'bench': FEASIBLE" in out
    assert "motor_not_conservative" in out  # every bench report says so


def test_thesis_cruise_is_infeasible(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["constant", "--params", "thesis_2008"]) == 1
    captured = capsys.readouterr()
    assert "INFEASIBLE" in captured.out and "demand 2.237 vs limit 0.9" in captured.out
    assert "degenerate_slip_inversion" in captured.out
    assert "σ2" in captured.err  # the parameter set's load warning is passed on


def test_physical_motor_at_8_m_s_is_voltage_limited(capsys: pytest.CaptureFixture[str]) -> None:
    assert (
        main(
            [
                "constant",
                "--params",
                "bench_physical_motor",
                "--maneuver-set",
                "bench",
                "--json",
                "--no-consistency",
            ]
        )
        == 1
    )
    report = json.loads(capsys.readouterr().out)
    voltage = next(limit for limit in report["limits"] if limit["name"] == "voltage")
    assert not voltage["holds"] and voltage["worst_demand"] == pytest.approx(70.4, abs=0.1)


def test_list_and_bad_input(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--list", "--params", "bench_physical_motor"]) == 0
    assert "constant: constant roller surface speed 2.5 m/s" in capsys.readouterr().out
    assert main(["cruise"]) == 2
    assert "has no maneuver 'cruise'" in capsys.readouterr().err
    assert main(["ramp", "--params", "no_such_set"]) == 2
    assert main([]) == 2


def test_a_binary_params_file_is_a_one_line_error(
    tmp_path, capsys: pytest.CaptureFixture[str]
) -> None:
    binary = tmp_path / "params.yaml"
    binary.write_bytes(bytes(range(256)) * 8)
    assert main(["ramp", "--params", str(binary)]) == 2
    error = capsys.readouterr().err.strip()
    # One line naming the file (the wording is the parameter-file reader's once it handles binary
    # input).
    assert error.count("\n") == 0 and str(binary) in error and "Traceback" not in error
