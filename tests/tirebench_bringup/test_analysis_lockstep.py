"""A lockstep run of the real nodes, recorded, analysed: the metrics are the offline closed loop's.

Plant, trajectory and controller nodes run a 0.6 s maneuver in lockstep
over DDS while the recorder writes the bag; ``tirebench analyze`` of that
bag must give the docs/model.md §6 metrics that
:func:`tirebench_control.closed_loop.run_closed_loop` gives for the same
bench, maneuver, controller and start.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from tirebench_bag import load_bag
from tirebench_bringup import analysis
from tirebench_bringup.node_process import wait_until

pytestmark = pytest.mark.ros

TOPICS = (
    "/tirebench/plant_state",
    "/tirebench/reference",
    "/tirebench/motor_command",
    "/tirebench/controller_state",
)


def _flatten(mapping: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in mapping.items():
        out.update(
            _flatten(value, f"{prefix}{key}.")
            if isinstance(value, dict)
            else {f"{prefix}{key}": value}
        )
    return out


def test_recorded_lockstep_run_has_the_offline_metrics(
    node_launcher, graph, tmp_path, short_maneuver_file, offline_run
):
    from tirebench_model.parameters import load_parameter_set, parameter_set_path
    from tirebench_msgs.srv import ResetBench, StartManeuver
    from tirebench_trajectory.initial_state import initial_bench_state
    from tirebench_trajectory.maneuver_presets import load_maneuver

    params_file = str(parameter_set_path("bench"))
    bag = tmp_path / "bag"
    recorder = node_launcher.run_node(
        "tirebench_bringup",
        "recorder_node",
        "--params-file",
        params_file,
        "-p",
        f"output:={bag}",
        "-p",
        f"parameter_file:={params_file}",
        "-p",
        "maneuver:=short_ramp",
        "-p",
        "controller:=backstepping",
        "-p",
        "stop_on_done:=true",
        "-p",
        "notes:=['operator=pytest']",
        name="recorder",
    )
    common = ("--params-file", params_file, "-p", "mode:=lockstep")
    plant = node_launcher.run_node("tirebench_plant", "plant_node", *common, name="plant")
    node_launcher.run_node(
        "tirebench_trajectory",
        "trajectory_node",
        *common,
        "-p",
        "maneuver:=short_ramp",
        "-p",
        f"maneuver_set:={short_maneuver_file}",
        name="trajectory",
    )
    controller = node_launcher.run_node(
        "tirebench_control",
        "controller_node",
        *common,
        "-p",
        "controller:=backstepping",
        "-p",
        "reference_wait:=5.0",
        name="controller",
    )
    # Start only when the recorder's subscriptions have matched every publisher, and the
    # controller's and the plant's theirs (reader side: a reference or command that reaches a
    # reader before it knows its writer is lost, VOLATILE).
    assert wait_until(
        lambda: all(f"{t}: 1 publisher(s) matched" in recorder.log_text() for t in TOPICS), 60
    ), recorder.log_text()
    for node, inputs in (
        (controller, ("/tirebench/plant_state", "/tirebench/reference")),
        (plant, ("/tirebench/motor_command",)),
    ):
        assert wait_until(
            lambda node=node, inputs=inputs: all(
                f"{t}: 1 publisher(s) matched" in node.log_text() for t in inputs
            ),
            60,
        ), node.log_text()
    graph.spin(0.3)

    for topic, subscribers in (
        ("/tirebench/plant_state", 2),
        ("/tirebench/reference", 2),
        ("/tirebench/motor_command", 2),
    ):
        assert graph.wait_for_endpoints(topic, publishers=1, subscribers=subscribers, timeout=60), (
            topic
        )
    graph.spin(0.5)

    params = load_parameter_set("bench")
    start = initial_bench_state(load_maneuver("short_ramp", params, short_maneuver_file), params)
    # Reset, then start: the plant publishes state 0 and waits for its command; the controller
    # waits (reference_wait, 5 s here) for reference 0, which the start publishes.
    reset = graph.call_service(
        ResetBench,
        "/tirebench/reset",
        ResetBench.Request(
            tire_speed=start.tire_speed,
            roller_speed=start.roller_speed,
            current=start.current,
            friction_at_steady_state=start.friction_at_steady_state,
            step=0,
            time=0.0,
        ),
        timeout=20.0,
    )
    assert reset.success, reset.message
    started = graph.call_service(
        StartManeuver,
        "/tirebench/start",
        StartManeuver.Request(maneuver="short_ramp", first_step=0),
        timeout=20.0,
    )
    assert started.success, started.message
    assert recorder.wait(120) == 0, recorder.log_text()  # stop_on_done: it closes the bag by itself

    loaded = load_bag(bag)
    assert loaded.complete and loaded.info.custom_data["tirebench.closed_by"] == "maneuver done"
    for topic in TOPICS:
        counts = loaded.counts.topics[topic]
        assert counts.missed == 0 and counts.out_of_order == 0 and counts.first_step == 0, (
            topic,
            counts,
        )
    run = analysis.analyze_bag(bag)
    offline = offline_run("backstepping", short_maneuver_file)
    assert len(run.signals) == len(offline.series["time"]) == started.last_step + 1
    assert run.signals.warnings == []
    got, expected = (
        _flatten(dataclasses.asdict(run.metrics)),
        _flatten(dataclasses.asdict(offline.metrics)),
    )
    assert got.keys() == expected.keys()
    for key, value in expected.items():
        if isinstance(value, bool) or (isinstance(value, float) and math.isinf(value)):
            assert got[key] == value, key
        else:
            assert got[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
    assert run.bag.run.notes == {"operator": "pytest"} and run.bag.run.parameter_set == "bench"
    # The gains the controller node ran with, read from its parameters (library defaults here).
    assert run.bag.run.gains["slip_gain"] == 50.0 and run.bag.run.gains["current_gain"] == 500.0
