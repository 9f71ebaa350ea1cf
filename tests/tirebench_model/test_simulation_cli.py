"""Offline simulation API (open and closed loop, CSV) and the command line."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from tirebench_model.cli import main
from tirebench_model.dynamics import BenchMeasurement
from tirebench_model.operating_point import operating_point
from tirebench_model.parameters import BenchParameters
from tirebench_model.simulation import SERIES_UNITS, InitialState, simulate, simulate_open_loop


def test_open_loop_run_samples_and_counters(bench: BenchParameters) -> None:
    result = simulate_open_loop(
        bench, lambda t: 30.0 if t < 0.01 else math.nan, 0.02, control_period=1e-3
    )
    assert result.time.shape == (21,)
    np.testing.assert_allclose(result.time, np.arange(21) * 1e-3, rtol=0, atol=1e-15)
    assert result.voltage_clip_count == 10 and result.non_finite_command_count == 10
    assert np.all(result.voltage_applied[:10] == 24.0) and np.all(
        result.voltage_applied[10:] == 0.0
    )
    assert result.slip_velocity[0] == 0.0 and result.current[0] == 0.0
    with pytest.raises(ValueError, match="whole number"):
        simulate_open_loop(bench, 1.0, 0.0105)


def test_closed_loop_controller_sees_the_measurement(bench: BenchParameters) -> None:
    point = operating_point(bench, 4.0)
    seen: list[BenchMeasurement] = []

    def speed_controller(t: float, measurement: BenchMeasurement) -> float:
        seen.append(measurement)
        # a proportional roller-speed loop around the cruise voltage
        return point.voltage + 20.0 * (point.roller_speed * 1.1 - measurement.roller_speed)

    result = simulate(
        bench,
        speed_controller,
        2.0,
        initial=InitialState(point.current, point.tire_speed, point.roller_speed),
    )
    assert len(seen) == len(result.time)
    assert seen[5].roller_speed == result.roller_speed[5] and seen[5].current == result.current[5]
    assert result.roller_speed[-1] > point.roller_speed  # the loop speeds the roller up


def test_csv_round_trip(bench: BenchParameters, tmp_path: Path) -> None:
    result = simulate_open_loop(bench, 3.0, 0.01)
    path = result.to_csv(tmp_path / "run.csv")
    with path.open(encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == [f"{name} [{unit}]" for name, unit in SERIES_UNITS.items()]
    data = np.array(rows[1:], dtype=float)
    for column, name in enumerate(SERIES_UNITS):
        np.testing.assert_array_equal(data[:, column], result.series[name])


def test_cli_simulate_writes_csv_and_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "out.csv"
    assert (
        main(
            [
                "simulate",
                "--speed",
                "8",
                "--voltage",
                "7.2",
                "--duration",
                "0.05",
                "--csv",
                str(target),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "parameter set 'bench'" in out and "not energy-conserving" in out
    assert target.is_file()
    assert main(["consistency", "-p", "bench_physical_motor"]) == 0
    assert "70.4" in capsys.readouterr().out


def test_cli_reports_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "-p", "no_such_set"]) == 2
    assert "unknown parameter set" in capsys.readouterr().err
    assert main(["simulate", "-p", "thesis_2008", "--speed", "8"]) == 2
    err = capsys.readouterr().err
    assert "cannot start in steady rolling" in err and "viscous_friction" in err
    profile = tmp_path / "v.csv"
    profile.write_text("time,voltage\n0,1\n0.01,2\n", encoding="utf-8")
    assert main(["simulate", "--voltage-csv", str(profile), "--duration", "0.02"]) == 0
