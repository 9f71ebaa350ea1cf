"""One sweep run: the offline closed loop with the plant's safety rules, judged (issue 22)."""

from __future__ import annotations

import numpy as np
import pytest
from sweep_support import write_maneuvers

from tirebench_bringup.sweep.rows import metric_columns
from tirebench_bringup.sweep.runs import execute, simulate
from tirebench_bringup.sweep.spec import spec_from_mapping


@pytest.fixture(scope="module")
def maneuvers(tmp_path_factory):
    return write_maneuvers(tmp_path_factory.mktemp("sweep_runs"))


def one_run(maneuvers, **axes):
    spec = spec_from_mapping(
        {"runs": [{"maneuver_set": str(maneuvers), "maneuver": "short_ramp", **axes}]}
    )
    return spec.runs[0]


@pytest.fixture(scope="module")
def plain(maneuvers):
    return plain_closed_loop(maneuvers)


def plain_closed_loop(maneuvers, kind="backstepping"):
    """The run as the lockstep test builds it: no sweep code, no supervisor."""
    from tirebench_control.closed_loop import run_closed_loop
    from tirebench_control.controller_factory import build_controller
    from tirebench_model.friction import make_friction_model
    from tirebench_model.parameters import load_parameter_set
    from tirebench_trajectory.initial_state import initial_bench_state
    from tirebench_trajectory.maneuver_presets import load_maneuver

    params = load_parameter_set("bench")
    trajectory = load_maneuver("short_ramp", params, maneuvers).trajectory(params)
    controller = build_controller(kind, params, make_friction_model(params))
    return run_closed_loop(
        params,
        trajectory.sample_steps(1e-3),
        controller,
        control_period=1e-3,
        initial=initial_bench_state(trajectory, params).as_initial_state(),
    )


def test_a_run_within_the_limits_is_the_plain_closed_loop(maneuvers, plain):
    run = one_run(maneuvers)
    supervised = simulate(run, 1e-3)["result"]
    for name in ("current", "tire_speed", "roller_speed", "voltage_command", "voltage_applied"):
        assert np.array_equal(supervised.series[name], plain.series[name]), name
    row = execute(run, 1e-3, 0.01)
    assert row["status"] == "ok" and row["verdict_valid"] and row["feasible"]
    assert row["slip_velocity_error_rms"] == plain.metrics.slip_velocity_error.rms
    assert row["peak_current"] == plain.metrics.peak_current
    assert set(metric_columns()) <= set(row)
    assert "not energy-conserving" in row["notes"]  # the bench set's motor constant, said


def test_a_run_over_the_current_limit_trips_where_the_current_first_exceeds_it(maneuvers, plain):
    current = np.abs(plain.series["current"])
    limit = float(np.max(current[:150]))  # the ramp's current rises past it later
    assert np.any(current > limit)
    first = int(np.flatnonzero(current > limit)[0])
    assert first >= 150
    run = one_run(maneuvers, **{"plant.over_current_limit": limit})
    row = execute(run, 1e-3, 0.01)
    assert row["status"] == "ok" and row["verdict_valid"] is False
    assert row["invalidating"] == "over_current_trip"
    assert row["first_invalid_step"] == first
    assert "over-current" in row["trip_reason"]
    assert row["metrics_steps"] == first  # the valid part only
    # the supervisor applied 0 V from the trip on
    parts = simulate(run, 1e-3)
    applied = parts["result"].series["voltage_applied"]
    assert np.all(applied[first:-1] == 0.0) and np.any(applied[:first] != 0.0)
    assert np.array_equal(
        parts["result"].series["current"][: first + 1], plain.series["current"][: first + 1]
    )


def test_an_infeasible_maneuver_is_a_row_with_its_reason(maneuvers):
    row = execute(one_run(maneuvers, maneuver="too_fast"), 1e-3, 0.01)
    assert row["status"] == "infeasible" and row["feasible"] is False
    assert row["reason"].startswith("maneuver infeasible:") and row["tightest_margin"] < 0


def test_a_run_that_raises_is_a_row_with_its_reason(maneuvers, monkeypatch):
    from tirebench_bringup.sweep import runs

    def broken(*args, **kwargs):
        raise RuntimeError("integrator exploded")

    monkeypatch.setattr(runs, "simulate", broken)
    row = execute(one_run(maneuvers), 1e-3, 0.01)
    assert row["status"] == "failed" and "RuntimeError: integrator exploded" in row["reason"]
