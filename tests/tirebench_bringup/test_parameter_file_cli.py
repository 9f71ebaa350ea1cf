"""The CLI reads parameter files with the nodes' reader: exit 2, one last line naming file and key
(issue 14)."""

from __future__ import annotations

import pytest
from parameter_file_support import MALFORMED, write_malformed

from tirebench_bringup.cli import main as tirebench

COMMANDS = {  # how each command is given a parameter file
    "check": lambda path: ["check", "ramp", "--params", str(path)],
    "simulate": lambda path: ["simulate", "--params", str(path), "--duration", "0.01"],
    "launch": lambda path: ["launch", "--params", str(path), "--maneuver", "ramp"],
}


def last_stderr_line(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.strip().splitlines()[-1]


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_parameter_files(tmp_path, capsys, command, case):
    path, key = write_malformed(tmp_path)[case]
    assert tirebench(COMMANDS[command](path)) == 2
    last = last_stderr_line(capsys)
    assert str(path) in last and key in last, last


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_supply_voltage_1e9_is_read_as_the_nodes_read_it(tmp_path, capsys, command):
    from tirebench_model.parameters import parameter_set_path

    path = tmp_path / "huge.yaml"
    path.write_text(
        parameter_set_path("bench")
        .read_text()
        .replace("supply_voltage: 24.0", "supply_voltage: 1e9")
    )
    assert tirebench(COMMANDS[command](path)) == 2
    last = last_stderr_line(capsys)
    assert (
        str(path) in last
        and "'supply_voltage' = 1000000000.0 is above 'driver_voltage_rating'" in last
    ), last


def test_launch_refuses_a_set_value_no_node_could_take(capsys):
    assert tirebench(["launch", "--set", "plant.tire_speed_limit:=[1, a]"]) == 2
    last = last_stderr_line(capsys)
    assert "tire_speed_limit" in last and "one type" in last, last


@pytest.mark.parametrize(
    "line,value",
    [
        ("roller_inertia: 0.389", "roller_inertia: 1e308"),
        ("armature_inductance: 0.0201", "armature_inductance: 1e-300"),
    ],
)
def test_a_bench_the_model_cannot_run_is_one_line_not_a_traceback(tmp_path, capsys, line, value):
    """Each value is inside its range (positive, finite); the bench they make is not one the
    model can follow (overflow, a runaway state): check says so in one line, exit 2."""
    from tirebench_model.parameters import parameter_set_path

    path = tmp_path / "absurd.yaml"
    text = parameter_set_path("bench").read_text()
    assert line in text
    path.write_text(text.replace(line, value))
    assert tirebench(COMMANDS["check"](path)) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "Warning" not in err, err
    (only,) = err.strip().splitlines()
    assert only.startswith("tirebench check: the bench model cannot follow 'ramp'"), only
    assert str(path) in only, only
