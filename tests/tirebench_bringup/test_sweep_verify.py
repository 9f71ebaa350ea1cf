"""``tirebench sweep --verify``: a run that trips, re-run through the nodes in lockstep over
DDS, equals its offline sweep row, verdict included (issue 22)."""

from __future__ import annotations

import numpy as np
import pytest
from sweep_support import write_maneuvers, write_spec

pytestmark = pytest.mark.ros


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
