"""Replay over DDS: recorded bytes out again, paced by log or bench time, driving a controller
node."""

from __future__ import annotations

import re
import sys

import numpy as np
import pytest

from tirebench_bag.loader import read_raw
from tirebench_bringup.replay import plan_replay

pytestmark = pytest.mark.ros


def start_replay(node_launcher, bag, *args: str):
    return node_launcher.run_command(
        "replay", [sys.executable, "-m", "tirebench_bringup.cli", "replay", str(bag), *args]
    )


def subscribe_raw(graph, topics: dict[str, str]) -> dict[str, list[bytes]]:
    import importlib

    from tirebench_node.topics import BENCH_QOS

    received: dict[str, list[bytes]] = {topic: [] for topic in topics}
    for topic, type_name in topics.items():
        package, _, name = type_name.split("/")
        cls = getattr(importlib.import_module(f"{package}.msg"), name)
        graph.node.create_subscription(cls, topic, received[topic].append, BENCH_QOS, raw=True)
    return received


def test_plan_orders_by_log_or_bench_time(synthetic_bag):
    bag = synthetic_bag(steps=50)
    raw = read_raw(bag)
    by_log = plan_replay(raw)
    assert [t for _, t, _ in by_log.messages[:5]] == [
        "/clock",
        "/tirebench/plant_state",
        "/tirebench/reference",
        "/tirebench/motor_command",
        "/tirebench/controller_state",
    ]
    offsets = np.array([o for o, _, _ in by_log.messages])
    np.testing.assert_allclose(
        offsets, np.arange(len(offsets)) * 0.2e-3, atol=1e-12
    )  # log time, 0.2 ms apart
    by_stamp = plan_replay(
        raw, clock="sim", topics=["/tirebench/plant_state"], remap={"/clock": "/sim_clock"}
    )
    assert set(by_stamp.topics) == {
        "/tirebench/plant_state",
        "/sim_clock",
    }  # the bag's /clock, remapped
    offsets = [o for o, t, _ in by_stamp.messages if t == "/tirebench/plant_state"]
    np.testing.assert_allclose(
        offsets, np.arange(50) * 1e-3, atol=1e-12
    )  # bench time, 1 ms per step
    with pytest.raises(Exception, match="has no topic /nope"):
        plan_replay(raw, topics=["/nope"])


def test_replay_republishes_the_recorded_bytes_paced_by_log_time(
    node_launcher, graph, synthetic_bag
):
    bag = synthetic_bag(steps=400)  # 2000 messages over 0.4 s of log time
    received = subscribe_raw(
        graph,
        {
            "/tirebench/plant_state": "tirebench_msgs/msg/PlantState",
            "/tirebench/reference": "tirebench_msgs/msg/Reference",
            "/clock": "rosgraph_msgs/msg/Clock",
        },
    )
    process = start_replay(
        node_launcher,
        bag,
        "--rate",
        "0.5",
        "--topics",
        "/tirebench/plant_state",
        "/tirebench/reference",
        "/clock",
        "--wait-subscribers",
        "1",
    )
    assert graph.wait_for(lambda: process.returncode is not None, 60), process.log_text()
    graph.spin(0.3)
    assert process.returncode == 0, process.log_text()
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock

    from tirebench_msgs.msg import PlantState, Reference

    # The same messages in the same order (the wire may pad the CDR payload
    # differently, so the comparison is by value, not by byte).
    written = synthetic_bag.written[bag]
    for topic, cls in (
        ("/tirebench/plant_state", PlantState),
        ("/tirebench/reference", Reference),
        ("/clock", Clock),
    ):
        expected = [deserialize_message(data, cls) for t, _, _, data in written if t == topic]
        assert [deserialize_message(data, cls) for data in received[topic]] == expected, topic
        assert len(expected) == 400
    seconds = float(
        re.search(r"published 1200 messages in ([0-9.]+) s", process.log_text()).group(1)
    )
    # 0.4 s of log time at half speed: never faster than that (and not stalled).
    assert 0.95 * 0.8 <= seconds < 10.0


def test_a_replayed_plant_stream_drives_a_controller_node(
    node_launcher, graph, tmp_path, short_maneuver_file, offline_run, bagkit
):
    """The recorded plant states and references, remapped into another namespace, into a new
    controller node: its answers are the recorded run's, step for step."""
    from tirebench_model.parameters import parameter_set_path
    from tirebench_msgs.msg import ControllerState
    from tirebench_node.topics import BENCH_QOS

    result = offline_run("backstepping", short_maneuver_file)
    bag = bagkit.write_closed_loop_bag(result, tmp_path / "bag", "backstepping")
    answers: dict[int, ControllerState] = {}
    subscription = graph.node.create_subscription(
        ControllerState,
        "/replayed/controller_state",
        lambda m: answers.__setitem__(m.step, m),
        BENCH_QOS,
    )
    node_launcher.run_node(
        "tirebench_control",
        "controller_node",
        "--params-file",
        str(parameter_set_path("bench")),
        "-p",
        "mode:=lockstep",
        "-p",
        "controller:=backstepping",
        # No plant waits for these answers: a replay held up by the suite's load may deliver a
        # state's reference later than the 0.4 s a plant's command timeout leaves (as in
        # test_analysis_lockstep).
        "-p",
        "reference_wait:=5.0",
        "-r",
        "__ns:=/replayed",
        name="controller",
    )
    # The controller's answers must reach us from the first one: wait for the match (reader side).
    assert graph.wait_for(lambda: subscription.get_publisher_count() >= 1, 60)
    process = start_replay(
        node_launcher,
        bag,
        "--clock",
        "sim",
        "--topics",
        "/tirebench/plant_state",
        "/tirebench/reference",
        "--remap",
        "/tirebench/plant_state:=/replayed/plant_state",
        "--remap",
        "/tirebench/reference:=/replayed/reference",
        "--remap",
        "/clock:=/replayed/clock",
        "--wait-subscribers",
        "1",
        "--wait-timeout",
        "60",
        "--wait-settle",
        "2",
    )
    count = len(result.series["time"])
    assert graph.wait_for(lambda: len(answers) >= count, 90), (len(answers), process.log_text())
    assert process.wait(30) == 0, process.log_text()
    series = result.series
    for k in range(count):
        answer = answers[k]
        assert not answer.input_fault, k
        assert answer.voltage == pytest.approx(
            series["voltage_command"][k], rel=1e-12, abs=1e-12
        ), k
        assert answer.virtual_current == pytest.approx(
            series["current_reference"][k], rel=1e-12, abs=1e-15
        ), k
        assert answer.slip_velocity_error == pytest.approx(
            series["slip_velocity_error"][k], rel=1e-12, abs=1e-15
        )
