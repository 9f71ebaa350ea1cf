"""Runs through bags, and fitted parameter files through the loaders the nodes use."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tirebench_identification.bag_export import write_run_bag
from tirebench_identification.parameter_set_writer import write_parameter_file
from tirebench_identification.run_data import RunDataError, load_run
from tirebench_model.parameters import load_friction_preset, load_parameter_set


@pytest.fixture(scope="module")
def steps_bag(distributed_runs, tmp_path_factory):
    return write_run_bag(distributed_runs["steps"], tmp_path_factory.mktemp("bags") / "steps")


def test_a_run_survives_the_bag_unchanged(steps_bag, distributed_runs, nominal):
    run = distributed_runs["steps"]
    back = load_run(steps_bag)
    for name in (
        "time",
        "tire_speed",
        "roller_speed",
        "current",
        "slip_velocity",
        "slip_ratio",
        "friction_coefficient",
        "normal_load",
    ):
        np.testing.assert_allclose(
            getattr(back, name), getattr(run, name), rtol=0, atol=1e-9, err_msg=name
        )
    np.testing.assert_array_equal(back.interval_voltage[:-1], run.interval_voltage[:-1])
    assert np.isnan(back.interval_voltage[-1])
    assert back.procedure == "slip_steps_and_reversals" and back.friction_source == "simulated"
    assert back.parameters == nominal  # what the nodes ran with: the nominal bench, not the truth
    assert back.notes["bench"] == "simulated"


def test_the_bag_is_a_standard_rosbag2_bag(steps_bag, distributed_runs):
    """An independent reader (rosbags) decodes the same samples, and the applied voltage is the
    previous interval's."""
    from rosbags.highlevel import AnyReader

    with AnyReader([steps_bag]) as reader:
        connection = next(c for c in reader.connections if c.topic == "/tirebench/plant_state")
        messages = [
            reader.deserialize(raw, connection.msgtype)
            for _, _, raw in reader.messages([connection])
        ]
    run = distributed_runs["steps"]
    assert [m.step for m in messages] == list(range(len(run)))
    assert messages[500].tire_speed == run.tire_speed[500]
    assert messages[501].applied_voltage == run.interval_voltage[500]


def test_a_bag_with_missing_steps_is_refused(distributed_runs, tmp_path):
    run = distributed_runs["steps"]
    keep = np.r_[0:100, 105 : len(run)]
    gappy = dataclasses.replace(
        run,
        **{
            name: getattr(run, name)[keep]
            for name in (
                "time",
                "tire_speed",
                "roller_speed",
                "current",
                "interval_voltage",
                "slip_velocity",
                "slip_ratio",
                "friction_coefficient",
                "normal_load",
            )
        },
    )
    path = write_run_bag(gappy, tmp_path / "gappy")
    # write_run_bag numbers the steps 0..n-1; re-number them with a gap by rewriting through the
    # raw reader.
    from tirebench_bag import BagWriter, read_raw

    raw = read_raw(path)
    channel = raw.channels["/tirebench/plant_state"]
    target = tmp_path / "with_gap"
    with BagWriter(target) as writer:
        topic = writer.add_topic(
            "/tirebench/plant_state", channel.schema_name, definition=channel.schema_text
        )
        for k, message in enumerate(raw.messages):
            if not 100 <= k < 105:
                writer.write(topic, message.data, message.log_time, message.publish_time)
    with pytest.raises(RunDataError, match="5 plant steps are missing"):
        load_run(target)


def test_a_bag_without_plant_states_is_refused(tmp_path):
    from tirebench_bag import BagWriter

    with BagWriter(tmp_path / "empty") as writer:
        writer.add_topic("/tirebench/motor_command", "tirebench_msgs/msg/MotorCommand")
    with pytest.raises(RunDataError, match="not a bench run"):
        load_run(tmp_path / "empty")


@pytest.fixture(scope="module")
def fitted_file(nominal, tmp_path_factory):
    friction = load_friction_preset(
        "cdw1999", bristle_stiffness=46.123456789, bristle_damping=4.01, static_friction=0.97
    )
    # As a fit makes it: values, no preset.
    fitted = dataclasses.replace(
        nominal, name="bench_fitted_test", friction=dataclasses.replace(friction, preset="")
    )
    path = write_parameter_file(
        fitted, tmp_path_factory.mktemp("fitted") / "fitted.yaml", "fitted by a test\n\nσ0 ± …"
    )
    return fitted, path


def test_fitted_file_loads_with_the_plant_library(fitted_file):
    fitted, path = fitted_file
    assert load_parameter_set(path) == fitted
    text = path.read_text(encoding="utf-8")
    assert text.startswith(
        "# fitted by a test\n#\n# σ0 ± …\n/**:\n  ros__parameters:\n    name: bench_fitted_test"
    )
    assert "preset" not in text  # every value is in the file


def test_fitted_file_is_a_complete_set_for_the_nodes(fitted_file):
    """node_parameters semantics: a params file with a `name` is the whole bench, as the plant and
    controller read it."""
    import rclpy
    from rclpy.node import Node

    from tirebench_control.controller_node import OWN_PARAMETERS as CONTROLLER_OWN
    from tirebench_plant.bench_parameters import bench_parameters
    from tirebench_plant.plant_node import OWN_PARAMETERS as PLANT_OWN

    fitted, path = fitted_file
    context = rclpy.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(path)], context=context)
    try:
        for own in (PLANT_OWN, CONTROLLER_OWN):
            node = Node(
                "fitted_parameters_check",
                context=context,
                automatically_declare_parameters_from_overrides=True,
            )
            try:
                assert bench_parameters(node, own) == fitted
            finally:
                node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.ros
def test_plant_and_controller_nodes_start_with_the_fitted_file(fitted_file, node_launcher):
    import time

    _, path = fitted_file
    processes = {
        name: node_launcher.run_node(package, executable, "--ros-args", "--params-file", str(path))
        for name, package, executable in (
            ("plant", "tirebench_plant", "plant_node"),
            ("controller", "tirebench_control", "controller_node"),
        )
    }
    deadline = time.monotonic() + 60.0
    expected = {"plant": "plant ready", "controller": "controller ready"}
    while time.monotonic() < deadline and not all(
        expected[n] in p.log_text() for n, p in processes.items()
    ):
        assert all(p.is_running() for p in processes.values()), {
            n: p.log_text()[-2000:] for n, p in processes.items()
        }
        time.sleep(0.2)
    for name, process in processes.items():
        log = process.log_text()
        assert expected[name] in log and "'bench_fitted_test'" in log, log[-2000:]
