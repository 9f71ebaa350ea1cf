"""Maneuver presets as data: shipped sets, validation, ROS-parameter form."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tirebench_model.parameters import flatten_mapping
from tirebench_trajectory.inverse_model import InverseModelTrajectory
from tirebench_trajectory.maneuver_presets import (
    ManeuverError,
    available_maneuver_sets,
    default_maneuver_set,
    load_maneuver,
    load_maneuver_set,
    maneuver_from_mapping,
)
from tirebench_trajectory.profiles import ramp_profile
from tirebench_trajectory.slip_commanded import SlipCommandedTrajectory


def test_shipped_sets(bench_maneuvers, physical_motor_maneuvers) -> None:
    assert {"bench", "bench_physical_motor"} <= set(available_maneuver_sets())
    thesis = {"constant", "ramp", "sinusoid", "braking_ramp"}
    assert thesis <= set(bench_maneuvers) and thesis <= set(physical_motor_maneuvers)
    assert default_maneuver_set("bench_physical_motor") == "bench_physical_motor"
    assert default_maneuver_set("thesis_2008") == "bench"  # the thesis's own maneuvers


def test_thesis_maneuvers_are_the_spec_defaults(bench_maneuvers) -> None:
    """docs/model.md §4: 8 m/s; 4 → 8 m/s at 1 m/s² from 1 s; 6 + 2·sin(2π·0.2·t); 8 → 4 at −1; 10 s
    each."""
    t = np.array([0.0, 1.0 - 0.1, 3.0, 5.0 + 0.1, 9.0])
    speeds = {
        name: bench_maneuvers[name].profile.evaluate(t).value
        for name in bench_maneuvers
        if bench_maneuvers[name].command == "speed"
    }
    np.testing.assert_allclose(speeds["constant"], 8.0)
    np.testing.assert_allclose(speeds["ramp"], [4.0, 4.0, 6.0, 8.0, 8.0], atol=1e-12)
    np.testing.assert_allclose(speeds["braking_ramp"], [8.0, 8.0, 6.0, 4.0, 4.0], atol=1e-12)
    np.testing.assert_allclose(
        speeds["sinusoid"], 6.0 + 2.0 * np.sin(2 * np.pi * 0.2 * t), atol=1e-15
    )
    assert all(bench_maneuvers[name].duration == 10.0 for name in speeds)


def test_trajectory_kind_follows_the_command(bench, bench_maneuvers) -> None:
    assert isinstance(bench_maneuvers["ramp"].trajectory(bench), InverseModelTrajectory)
    sweep = bench_maneuvers["slip_sweep"]
    assert sweep.command == "slip_ratio" and sweep.initial_speed == 8.0
    assert isinstance(load_maneuver("slip_sweep", bench).trajectory(bench), SlipCommandedTrajectory)


def test_flattened_ros_parameters_equal_the_nested_form(bench) -> None:
    nested = {
        "duration": 6.0,
        "description": "x",
        "speed": {"type": "ramp", "start": 4.0, "end": 8.0, "acceleration": 1.0, "start_time": 1.0},
    }
    flat = flatten_mapping(nested)
    assert "speed.start_time" in flat
    a, b = maneuver_from_mapping(nested, "r"), maneuver_from_mapping(flat, "r")
    t = np.linspace(0.0, 6.0, 61)
    np.testing.assert_array_equal(a.profile.evaluate(t).value, b.profile.evaluate(t).value)
    np.testing.assert_array_equal(
        a.profile.evaluate(t).value, ramp_profile(4.0, 8.0, 1.0, 1.0).evaluate(t).value
    )


@pytest.mark.parametrize(
    "spec, message",
    [
        ({"speed": {"type": "constant", "value": 8.0}}, "'duration' \\[s\\] is required"),
        ({"duration": 1.0}, "give exactly one of speed, slip_ratio, slip_velocity"),
        (
            {
                "duration": 1.0,
                "speed": {"type": "constant", "value": 8.0},
                "slip_ratio": {"type": "constant", "value": 0.0},
            },
            "give exactly one of",
        ),
        (
            {"duration": 1.0, "speed": {"type": "cosine"}},
            "speed.type: must be one of constant, ramp",
        ),
        ({"duration": 1.0, "speed": {"type": "constant"}}, "a constant profile needs value"),
        (
            {"duration": 1.0, "speed": {"type": "constant", "value": 8.0, "slope": 1}},
            "unknown key\\(s\\) slope",
        ),
        (
            {"duration": 1.0, "speed": {"type": "constant", "value": "fast"}},
            "speed.value: must be a number",
        ),
        ({"duration": -1.0, "speed": {"type": "constant", "value": 8.0}}, "duration: must be > 0"),
        (
            {"duration": 1000000.0, "speed": {"type": "constant", "value": 8.0}},
            "duration: 1e\\+06 s is too long: sampled every 1 ms it is 1e\\+09 samples, ≈ 156 GiB "
            "of memory; "
            "at most 3600 s",
        ),
        (
            {"duration": "1e6", "speed": {"type": "constant", "value": 8.0}},
            "duration: must be a number, got the text '1e6' \\(YAML reads an exponent without a "
            "decimal point as "
            "text: write 1000000.0\\)",
        ),
        (
            {"duration": 1.0, "speed": {"type": "ramp", "start": 4, "end": 8, "start_time": 1}},
            "exactly one of 'acceleration' or 'rate'",
        ),
        (
            {
                "duration": 1.0,
                "speed": {
                    "type": "ramp",
                    "start": 4,
                    "end": 8,
                    "acceleration": -1,
                    "start_time": 1,
                },
            },
            "sign of end − start",
        ),
        (
            {"duration": 1.0, "slip_ratio": {"type": "constant", "value": -0.1}},
            "needs 'initial_speed'",
        ),
        (
            {"duration": 1.0, "initial_speed": 8.0, "speed": {"type": "constant", "value": 8.0}},
            "'initial_speed' belongs to slip-commanded",
        ),
        (
            {"duration": 1.0, "speed": {"type": "constant", "value": 8.0}, "colour": "red"},
            "unknown key\\(s\\) colour",
        ),
    ],
)
def test_bad_definitions_name_the_key(spec: dict, message: str) -> None:
    with pytest.raises(ManeuverError, match=message) as caught:
        maneuver_from_mapping(spec, "mine", "user.yaml")
    assert "user.yaml: maneuvers.mine" in str(caught.value)


def test_user_file_with_a_csv_profile(tmp_path: Path, bench) -> None:
    samples = tmp_path / "data" / "speed.csv"
    samples.parent.mkdir()
    times = np.arange(0.0, 5.01, 0.05)
    samples.write_text(
        "time,speed\n" + "".join(f"{t:.2f},{5.0 + 0.5 * np.sin(t):.6f}\n" for t in times)
    )
    path = tmp_path / "mine.yaml"
    path.write_text(
        "maneuvers:\n"
        "  logged:\n"
        "    duration: 5.0\n"
        "    speed: {type: csv, file: data/speed.csv, smoothing_rms: 0.0}\n"
    )
    maneuver = load_maneuver("logged", maneuver_set=path)
    s = maneuver.trajectory(bench).sample([0.0, 2.5, 5.0])
    np.testing.assert_allclose(
        s.roller_surface_speed, 5.0 + 0.5 * np.sin([0.0, 2.5, 5.0]), atol=1e-5
    )
    # A bad row is named through the maneuver file.
    samples.write_text("time,speed\n0,5\n0.1,5\n0.2,0.1\n0.3,5\n0.4,5\n0.5,5\n")
    with pytest.raises(
        ManeuverError, match=r"mine.yaml: maneuvers.logged.speed: .*line 4: speed 0.1 m/s is below"
    ):
        load_maneuver_set(path)


def test_unknown_set_and_maneuver() -> None:
    with pytest.raises(ManeuverError, match="no maneuver set named 'nope'; shipped sets: bench"):
        load_maneuver_set("nope")
    with pytest.raises(ManeuverError, match="has no maneuver 'cruise'; it has constant, ramp"):
        load_maneuver("cruise")
    with pytest.raises(ManeuverError, match="does not exist"):
        load_maneuver_set("missing/file.yaml")
