"""The whole chain over ROS: plant, trajectory, controller and recorder nodes run an identification
procedure; the recorder's bag is fitted back (the bench's own friction, the fit started
elsewhere)."""

from __future__ import annotations

import sys

import pytest

from tirebench_identification.friction_fit import fit_dynamic
from tirebench_identification.friction_observation import observe_friction
from tirebench_identification.run_data import load_run
from tirebench_model.parameters import load_friction_preset, parameter_set_path

pytestmark = pytest.mark.ros

PROCEDURE = """maneuvers:
  short_steps:
    description: "test: one slip step and a reversal from 8 m/s. Needs: slip control. Runs 1.2 s."
    duration: 1.2
    initial_speed: 8.0
    slip_ratio:
      {type: polyline, times: [0.1, 0.2, 0.6, 0.7], values: [0.0, -0.05, -0.05, 0.02],
       blend_time: 0.1}
"""


def test_a_run_recorded_by_the_recorder_is_fitted(node_launcher, graph, tmp_path, nominal):
    from tirebench_msgs.srv import ResetBench, StartManeuver
    from tirebench_node import topics
    from tirebench_trajectory.initial_state import initial_bench_state
    from tirebench_trajectory.maneuver_presets import load_maneuver_set

    procedure = tmp_path / "procedure.yaml"
    procedure.write_text(PROCEDURE, encoding="utf-8")
    params = str(parameter_set_path("bench"))
    bag = tmp_path / "bag"
    recorder = node_launcher.run_command(
        "record",
        [
            sys.executable,
            "-m",
            "tirebench_bringup.cli",
            "record",
            "-o",
            str(bag),
            "--stop-on-done",
            "--params",
            "bench",
            "--maneuver",
            "short_steps",
            "--controller",
            "backstepping",
            "--note",
            "bench=simulated",
        ],
    )
    common = ["--ros-args", "--params-file", params, "-p", "mode:=lockstep"]
    node_launcher.run_node("tirebench_plant", "plant_node", *common)
    node_launcher.run_node(
        "tirebench_trajectory",
        "trajectory_node",
        *common,
        "-p",
        f"maneuver_set:={procedure}",
        "-p",
        "maneuver:=short_steps",
    )
    node_launcher.run_node(
        "tirebench_control", "controller_node", *common, "-p", "controller:=backstepping"
    )
    ns = "/" + topics.NAMESPACE + "/"
    for topic, publishers, subscribers in (
        (topics.PLANT_STATE, 1, 2),
        (topics.REFERENCE, 1, 2),
        (topics.MOTOR_COMMAND, 1, 2),
    ):
        assert graph.wait_for_endpoints(
            ns + topic, publishers=publishers, subscribers=subscribers, timeout=60
        )
    # As the launcher does: seeing the recorder in the graph does not mean every publisher
    # has matched it yet, and samples published before the match never reach it.
    graph.spin(2.0)
    maneuver = load_maneuver_set(procedure)["short_steps"]
    start = initial_bench_state(maneuver, nominal)
    reset = graph.call_service(
        ResetBench,
        ns + topics.RESET_SERVICE,
        ResetBench.Request(
            tire_speed=start.tire_speed,
            roller_speed=start.roller_speed,
            current=start.current,
            friction_at_steady_state=True,
            step=0,
            time=0.0,
        ),
        timeout=20.0,
    )
    assert reset.success, reset.message
    started = graph.call_service(
        StartManeuver,
        ns + topics.START_SERVICE,
        StartManeuver.Request(maneuver="short_steps"),
        timeout=20.0,
    )
    assert started.success, started.message
    assert recorder.wait(120) == 0, recorder.log_text()[-3000:]

    run = load_run(bag)
    assert (
        run.procedure == "short_steps"
        and run.parameters == nominal
        and run.notes["bench"] == "simulated"
    )
    assert run.duration >= maneuver.duration
    fit = fit_dynamic(
        [observe_friction(run.window(0.0, maneuver.duration))],
        nominal,
        load_friction_preset("cdw1999", bristle_stiffness=30.0, bristle_damping=3.0),
    )
    truth = nominal.friction.values
    assert fit.estimate("bristle_stiffness").value == pytest.approx(
        truth.bristle_stiffness, rel=1e-2
    )
    assert fit.estimate("bristle_damping").value == pytest.approx(truth.bristle_damping, rel=1e-2)
