"""The closed loop's controller schedule: a gain change from step k on, as the node applies it
(issue 14)."""

from __future__ import annotations

import numpy as np
import pytest

from tirebench_control.closed_loop import run_closed_loop
from tirebench_control.controller_factory import build_controller
from tirebench_trajectory.initial_state import initial_bench_state

STEPS = 300
SWITCH = 120


def _run(bench, bench_map, trajectories, references, kind, schedule_gains=None, **gains):
    start = initial_bench_state(trajectories["ramp"], bench).as_initial_state()
    schedule = (
        []
        if schedule_gains is None
        else [(SWITCH, build_controller(kind, bench, bench_map, schedule_gains))]
    )
    return run_closed_loop(
        bench,
        references["ramp"],
        build_controller(kind, bench, bench_map, gains),
        initial=start,
        steps=STEPS,
        controller_schedule=schedule,
    )


@pytest.mark.parametrize("kind,gain", [("backstepping", "slip_gain"), ("pi", "slip_bandwidth")])
def test_a_scheduled_change_holds_from_its_step(
    bench, bench_map, trajectories, references, kind, gain
):
    plain = _run(bench, bench_map, trajectories, references, kind)
    same = _run(bench, bench_map, trajectories, references, kind, schedule_gains={})
    changed = _run(bench, bench_map, trajectories, references, kind, schedule_gains={gain: 80.0})
    # Switching to the same gains changes nothing: the running state (PI integrators) carries over.
    assert np.array_equal(same.voltage_command, plain.voltage_command)
    assert np.array_equal(changed.voltage_command[:SWITCH], plain.voltage_command[:SWITCH])
    assert abs(changed.voltage_command[SWITCH] - plain.voltage_command[SWITCH]) > 1e-6
    assert any("retuned at steps 120" in note for note in changed.notes)


def test_a_schedule_may_not_change_the_kind(bench, bench_map, trajectories, references):
    start = initial_bench_state(trajectories["ramp"], bench).as_initial_state()
    with pytest.raises(ValueError, match="switches a backstepping controller to a pi one"):
        run_closed_loop(
            bench,
            references["ramp"],
            build_controller("backstepping", bench, bench_map),
            initial=start,
            steps=STEPS,
            controller_schedule=[(SWITCH, build_controller("pi", bench, bench_map))],
        )
