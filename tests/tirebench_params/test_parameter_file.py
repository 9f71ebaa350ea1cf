"""The one parameter-file reader and value parser (issue 14): rcl's rules, one-line errors."""

from __future__ import annotations

import math

import pytest
from parameter_file_support import MALFORMED, write_malformed

from tirebench_model.parameters import ParameterError, load_parameter_set, parameter_set_path
from tirebench_params.parameter_file import (
    ParameterFileError,
    parse_assignment,
    parse_value,
    read_parameter_file,
    ros_args_parameter_files,
)


@pytest.mark.parametrize(
    "text,expected",
    [
        ("1e9", 1e9),
        ("5e-5", 5e-5),
        ("1.4589e-4", 1.4589e-4),
        ("42", 42),
        ("-7", -7),
        ("0x1F", 31),
        ("010", 8),
        (".5", 0.5),
        ("1.", 1.0),
        ("true", True),
        ("on", True),
        ("Yes", True),
        ("n", False),
        ("OFF", False),
        ("bench", "bench"),
        ("1_000", "1_000"),
        ("1e999", "1e999"),
        (".inf", math.inf),
        ("-.inf", -math.inf),
        ("cdw1999", "cdw1999"),
    ],
)
def test_values_are_read_as_rcl_reads_them(text, expected):
    # rcl_yaml_param_parser: bool words, then strtoll(base 0), then strtod, else a string.
    value = parse_value(text)
    assert value == expected and type(value) is type(expected)


def test_nan_is_a_double():
    assert math.isnan(parse_value("nan")) and math.isnan(parse_value(".nan"))


def test_quoted_values_stay_strings(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(
        "/**:\n  ros__parameters:\n    a: '1e9'\n    b: 1e9\n    c: \"on\"\n    d: [1.0, 2.5]\n"
        "    g:\n      h: 3\n"
    )
    assert read_parameter_file(path).nodes["/**"] == {
        "a": "1e9",
        "b": 1e9,
        "c": "on",
        "d": [1.0, 2.5],
        "g.h": 3,
    }


def test_set_assignments_parse_like_the_file():
    assert parse_assignment("tire_speed_limit:=1e9") == ("tire_speed_limit", 1e9)
    assert parse_assignment("maneuver:='1e9'") == ("maneuver", "1e9")
    with pytest.raises(ParameterFileError, match="NAME:=VALUE"):
        parse_assignment("tire_speed_limit=3")


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_files_are_one_line_errors_naming_file_and_key(tmp_path, case):
    path, key = write_malformed(tmp_path)[case]
    with pytest.raises(ParameterFileError) as raised:
        read_parameter_file(path)
    message = str(raised.value)
    assert "\n" not in message and str(path) in message and key in message
    # load_parameter_set (check, simulate, analysis, identification) says the same.
    with pytest.raises(ParameterError) as again:
        load_parameter_set(path)
    assert str(again.value) == message


def test_supply_voltage_1e9_is_a_number_and_refused_by_its_rating(tmp_path):
    text = parameter_set_path("bench").read_text()
    path = tmp_path / "huge.yaml"
    path.write_text(text.replace("supply_voltage: 24.0", "supply_voltage: 1e9"))
    with pytest.raises(ParameterError) as raised:
        load_parameter_set(path)
    message = str(raised.value)
    assert "\n" not in message and str(path) in message
    assert "'supply_voltage' = 1000000000.0 is above 'driver_voltage_rating' = 48.0" in message


def test_ratings_default_when_left_out_and_may_be_given(tmp_path):
    bench = load_parameter_set("bench")
    assert (
        bench.tire_speed_rating,
        bench.roller_speed_rating,
        bench.driver_current_rating,
        bench.driver_voltage_rating,
    ) == (250.0, 80.0, 5.0, 48.0)
    text = parameter_set_path("bench").read_text()
    path = tmp_path / "rated.yaml"
    path.write_text(text + "    tire_speed_rating: 300.0\n")
    assert load_parameter_set(path).tire_speed_rating == 300.0


def test_params_files_are_found_only_inside_ros_args():
    argv = [
        "node",
        "--params-file",
        "not_ros.yaml",
        "--ros-args",
        "-p",
        "a:=1",
        "--params-file",
        "a.yaml",
        "--",
        "--params-file",
        "b.yaml",
        "--ros-args",
        "--params-file",
        "c.yaml",
    ]
    assert ros_args_parameter_files(argv) == ["a.yaml", "c.yaml"]
