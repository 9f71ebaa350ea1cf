"""Parameters changed during a lockstep run over DDS: applied from the announced step, or refused.

One recorded `tirebench launch` of a 2.5 s ramp.  While it runs, this process
(rclpy's ``AsyncParameterClient``, the services ``ros2 param set`` uses):

1. sets ``gains.slip_gain`` to an out-of-range value (refused, nothing changes),
2. sets ``gains.slip_gain`` to 80 (accepted; the controller announces the step k_g
   from which it applies),
3. tries to loosen the plant's ``tire_speed_limit`` (refused: loosening during a run)
   and to set it above its rating (refused),
4. tightens ``tire_speed_limit`` below the tire's speed (accepted; applies from step k_t).

Then: every command equals the offline closed loop with the same gain change at
the same step k_g (to 1e-9) up to the trip, and differs from the unchanged loop
after k_g; the plant trips at step k_t exactly; the bag and the report list both
changes with their steps.  Launched without ``--allow-retune``, the run is invalid
from k_g on (``parameter_change``), each change listed as old -> new.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from launch_support import launch_and_collect

pytestmark = pytest.mark.ros

PERIOD = 1e-3
MANEUVERS = """
maneuvers:
  long_ramp:
    description: "test: 6 -> 6.5 m/s at 1 m/s^2 from t = 0.2 s"
    duration: 2.5
    speed: {type: ramp, start: 6.0, end: 6.5, acceleration: 1.0, start_time: 0.2, blend_time: 0.1}
"""
GAIN_STEP_AFTER = 150  # the test changes the gain once the plant has passed this step
NEW_SLIP_GAIN = 80.0


class MidRunChanges:
    """The sequence of parameter requests, one after the other as the run goes on."""

    def __init__(self, graph) -> None:
        from rclpy.parameter_client import AsyncParameterClient

        self.controller = AsyncParameterClient(graph.node, "/tirebench/controller")
        self.plant = AsyncParameterClient(graph.node, "/tirebench/plant")
        self.results: dict[str, object] = {}
        self.future = None
        self.label = ""
        self.queue = ["bad_gain", "gain", "loosen", "above_rating", "tighten"]
        self.tightened_to = math.nan

    def __call__(self, run) -> None:
        from rclpy.parameter import Parameter

        if self.future is not None:
            if not self.future.done():
                return
            self.results[self.label] = self.future.result().results[0]
            self.future = None
        if not self.queue or not run.plant_states:
            return
        newest = max(run.plant_states)
        if newest < GAIN_STEP_AFTER:
            return
        if self.queue[0] == "tighten" and not any(
            "gains.slip_gain" in [p.name for p in e.changed_parameters]
            for e in run.parameter_changes
        ):
            return  # the gain change must be announced (applied) before the trip
        self.label = self.queue.pop(0)
        tire_speed = abs(run.plant_states[newest].tire_speed)
        if self.label == "bad_gain":
            self.future = self.controller.set_parameters([Parameter("gains.slip_gain", value=-1.0)])
        elif self.label == "gain":
            self.future = self.controller.set_parameters(
                [Parameter("gains.slip_gain", value=NEW_SLIP_GAIN)]
            )
        elif self.label == "loosen":
            self.future = self.plant.set_parameters([Parameter("tire_speed_limit", value=240.0)])
        elif self.label == "above_rating":
            self.future = self.plant.set_parameters([Parameter("tire_speed_limit", value=1e9)])
        else:
            self.tightened_to = round(0.5 * tire_speed, 3)
            self.future = self.plant.set_parameters(
                [Parameter("tire_speed_limit", value=self.tightened_to)]
            )


@pytest.fixture(scope="module")
def changed_run(tmp_path_factory, ros_env):
    from conftest import NodeLauncher

    from tirebench_bringup.graph import GraphObserver

    directory = tmp_path_factory.mktemp("runtime_parameters")
    maneuvers = directory / "maneuvers.yaml"
    maneuvers.write_text(MANEUVERS)
    launcher = NodeLauncher(ros_env, directory / "logs")
    try:
        with GraphObserver("runtime_parameters_test") as graph:
            changes = MidRunChanges(graph)
            run = launch_and_collect(
                graph,
                launcher,
                directory / "run",
                "--maneuver",
                "long_ramp",
                "--maneuver-set",
                str(maneuvers),
                "--params",
                "bench",
                "--controller",
                "backstepping",
                "--record",
                str(directory / "bag"),
                # Generous wall-clock waits: a loaded CI machine must not time a step out.
                "--set",
                "controller.reference_wait:=5.0",
                "--set",
                "plant.command_timeout:=10.0",
                during=changes,
            )
    finally:
        launcher.stop_all()
    return run, changes, directory, maneuvers


def change_step(run, node: str, name: str) -> tuple[int, object]:
    """The step an announced change applies from (its stamp is that step's bench time)."""
    for event in run.parameter_changes:
        for parameter in event.changed_parameters:
            if event.node == node and parameter.name == name:
                return round((event.stamp.sec + event.stamp.nanosec * 1e-9) / PERIOD), parameter
    raise AssertionError(f"no announced change of {name} by {node}: {run.parameter_changes}")


@pytest.fixture(scope="module")
def offline(changed_run):
    from tirebench_control.closed_loop import run_closed_loop
    from tirebench_control.controller_factory import build_controller
    from tirebench_model.friction import make_friction_model
    from tirebench_model.parameters import load_parameter_set
    from tirebench_trajectory.initial_state import initial_bench_state
    from tirebench_trajectory.maneuver_presets import load_maneuver

    run, _changes, _directory, maneuvers = changed_run
    gain_step, _ = change_step(run, "/tirebench/controller", "gains.slip_gain")
    params = load_parameter_set("bench")
    maneuver = load_maneuver("long_ramp", params, maneuvers)
    trajectory = maneuver.trajectory(params)
    reference = trajectory.sample_steps(PERIOD)
    start = initial_bench_state(maneuver, params).as_initial_state()

    def controller(**gains):
        return build_controller("backstepping", params, make_friction_model(params), gains)

    scheduled = run_closed_loop(
        params,
        reference,
        controller(),
        control_period=PERIOD,
        initial=start,
        controller_schedule=[(gain_step, controller(slip_gain=NEW_SLIP_GAIN))],
    )
    unchanged = run_closed_loop(
        params, reference, controller(), control_period=PERIOD, initial=start
    )
    return scheduled, unchanged


def test_refusals_carry_their_reasons(changed_run):
    _run, changes, _directory, _maneuvers = changed_run
    results = changes.results
    assert set(results) == {"bad_gain", "gain", "loosen", "above_rating", "tighten"}, results
    assert (
        not results["bad_gain"].successful
        and "slip_gain" in results["bad_gain"].reason
        and "outside its allowed range" in results["bad_gain"].reason
    )
    assert results["gain"].successful
    assert not results["loosen"].successful and "loosen" in results["loosen"].reason
    assert not results["above_rating"].successful and "250" in results["above_rating"].reason
    assert results["tighten"].successful


def test_gain_change_equals_the_offline_schedule(changed_run, offline):
    run, _changes, _directory, _maneuvers = changed_run
    scheduled, unchanged = offline
    gain_step, announced = change_step(run, "/tirebench/controller", "gains.slip_gain")
    trip_step, _ = change_step(run, "/tirebench/plant", "tire_speed_limit")
    assert announced.value.double_value == NEW_SLIP_GAIN
    assert GAIN_STEP_AFTER < gain_step < trip_step
    # Exactly one controller change was announced: the refused -1.0 left no trace.
    assert (
        sum(
            len(e.changed_parameters)
            for e in run.parameter_changes
            if e.node == "/tirebench/controller"
        )
        == 1
    )
    commands = np.array([run.commands[k].voltage for k in range(trip_step + 1)])
    currents = np.array([run.plant_states[k].current for k in range(trip_step + 1)])
    assert np.max(np.abs(commands - scheduled.series["voltage_command"][: trip_step + 1])) < 1e-9
    assert np.max(np.abs(currents - scheduled.series["current"][: trip_step + 1])) < 1e-9
    # Before the announced step the unchanged loop, from it on not.
    before = unchanged.series["voltage_command"][:gain_step]
    assert np.max(np.abs(commands[:gain_step] - before)) < 1e-9
    assert abs(commands[gain_step] - unchanged.series["voltage_command"][gain_step]) > 1e-6


def test_tightened_limit_trips_from_its_step(changed_run):
    run, changes, _directory, _maneuvers = changed_run
    trip_step, announced = change_step(run, "/tirebench/plant", "tire_speed_limit")
    assert announced.value.double_value == changes.tightened_to
    states = run.plant_states
    assert not any(states[k].over_speed_tripped for k in range(trip_step))
    assert states[trip_step].over_speed_tripped
    assert abs(states[trip_step].tire_speed) > changes.tightened_to
    assert all(states[k].applied_voltage == 0.0 for k in range(trip_step + 1, max(states) + 1))


def test_bag_and_report_list_the_changes(changed_run, tmp_path):
    from tirebench_bag import load_bag
    from tirebench_bringup import analysis

    run, _changes, directory, _maneuvers = changed_run
    gain_step, _ = change_step(run, "/tirebench/controller", "gains.slip_gain")
    trip_step, _ = change_step(run, "/tirebench/plant", "tire_speed_limit")
    bag = load_bag(directory / "bag")
    changes = bag.topic("/tirebench/parameter_changes")
    assert len(changes) == 2
    listed = bag.info.custom_data["tirebench.parameter_changes"]
    assert f"step {gain_step}: /tirebench/controller gains.slip_gain = 80.0" in listed
    assert f"step {trip_step}: /tirebench/plant tire_speed_limit = " in listed
    assert analysis.main([str(directory / "bag"), "--out", str(tmp_path / "report")]) in (0, 1)
    report = (tmp_path / "report" / "report.md").read_text()
    assert f"step {gain_step}: /tirebench/controller gains.slip_gain = 80.0" in report
    assert f"step {trip_step}: /tirebench/plant tire_speed_limit" in report
    # The verdict the report opens with lists each change with its old value.
    assert f"step {gain_step}: /tirebench/controller gains.slip_gain 50.0 -> 80.0" in report


def test_a_change_without_allow_retune_invalidates_the_run_from_its_step(changed_run):
    run, _changes, _directory, _maneuvers = changed_run
    gain_step, _ = change_step(run, "/tirebench/controller", "gains.slip_gain")
    trip_step, _ = change_step(run, "/tirebench/plant", "tire_speed_limit")
    headline = next(line for line in run.output.splitlines() if "run INVALID: " in line)
    assert f"parameter_change at step {gain_step}" in headline, headline
    assert f"step {gain_step}: /tirebench/controller gains.slip_gain 50.0 -> 80.0" in run.output
    assert f"step {trip_step}: /tirebench/plant tire_speed_limit 200.0 -> " in run.output
    # The refused loosening and the value above the rating are the run's notices.
    assert "refused_request" in run.output and "would loosen the limit" in run.output
