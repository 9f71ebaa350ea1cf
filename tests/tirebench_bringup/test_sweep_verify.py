"""``tirebench sweep --verify``: a run that trips, re-run through the nodes in lockstep over
DDS, equals its offline sweep row, verdict included (issue 22)."""

from __future__ import annotations

import numpy as np
import pytest
from sweep_support import write_maneuvers, write_spec


@pytest.mark.ros
def test_a_tripping_run_verified_over_dds_equals_the_offline_run(tmp_path, ros_env):
    from tirebench_bringup.sweep import engine
    from tirebench_bringup.sweep.results import table
    from tirebench_bringup.sweep.runs import simulate
    from tirebench_bringup.sweep.spec import load_spec
    from tirebench_bringup.sweep.verify import choose, verify_runs

    write_maneuvers(tmp_path)
    base = {"fixed": {"maneuver_set": "maneuvers.yaml", "maneuver": "short_ramp"}}
    probe = load_spec(write_spec(tmp_path, {**base, "runs": [{}]}, "probe.yaml"))
    current = np.abs(simulate(probe.runs[0], 1e-3)["result"].series["current"])
    limit = float(np.max(current[:150]))  # crossed later in the ramp: the run trips mid-way
    spec = load_spec(
        write_spec(
            tmp_path,
            {**base, "grid": {"plant.over_current_limit": [limit, 5.0]}},
        )
    )
    outcome = engine.run_sweep(spec, tmp_path / "out", serial=True)
    frame = table(outcome.rows, spec)
    tripped = frame[frame["plant.over_current_limit"] == limit].iloc[0]
    assert not tripped["verdict_valid"] and tripped["invalidating"] == "over_current_trip"
    assert choose(frame, 1) == [int(tripped["run"])]  # the invalid run is checked first

    (check,) = verify_runs(spec, frame, 1, tmp_path / "verify", env=ros_env)
    assert check.launch_exit == 4, (tmp_path / "verify").glob("*/launch.log")
    assert check.equal, check.line()
    assert check.max_difference <= 1e-9
    assert "over_current_trip at step" in check.lockstep_verdict
    assert check.lockstep_verdict.split("step")[1].split()[0].strip(";") == str(
        tripped["first_invalid_step"]
    )


def test_the_comparison_names_a_differing_sample_and_a_differing_verdict(tmp_path):
    """Without a launch: a bag-like record of the offline run compares equal; one changed
    sample, or a verdict with another first step, is named."""
    from types import SimpleNamespace

    from tirebench_bringup.sweep.runs import simulate, verdict_of
    from tirebench_bringup.sweep.spec import load_spec
    from tirebench_bringup.sweep.verify import compare
    from tirebench_bringup.verdict import RunEvent, judge

    write_maneuvers(tmp_path)
    base = {"fixed": {"maneuver_set": "maneuvers.yaml", "maneuver": "short_ramp"}}
    (run,) = load_spec(write_spec(tmp_path, {**base, "runs": [{}]})).runs
    parts = simulate(run, 1e-3)
    series = parts["result"].series
    offline = verdict_of(series, [], parts["limits"], 0.01)
    steps = np.arange(len(series["time"]))

    def bag(current_shift=0.0, verdict=offline):
        plant = {
            "step": steps,
            "tire_speed": series["tire_speed"],
            "roller_speed": series["roller_speed"],
            "current": series["current"] + current_shift * (steps == 300),
        }
        controller = {"step": steps, "voltage": series["voltage_command"]}
        topics = {"/tirebench/plant_state": plant, "/tirebench/controller_state": controller}
        return SimpleNamespace(topic=topics.__getitem__, verdict=verdict)

    assert compare(series, offline, bag()) == ([], 0.0, "run VALID: no fail-safe event")
    problems, worst, _ = compare(series, offline, bag(current_shift=1e-6))
    assert problems == ["current differs by 1e-06"] and worst == pytest.approx(1e-6)
    tripped = judge([RunEvent("over_current_trip", 12)], len(steps))
    problems, _, headline = compare(series, offline, bag(verdict=tripped))
    assert "verdict valid False over DDS, True offline" in problems[0]
    assert "over_current_trip" in problems[1] and "step 12" in headline
