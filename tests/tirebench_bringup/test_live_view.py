"""Watching a lockstep run live through the Foxglove WebSocket server (issue 21).

Two recorded lockstep runs of the same maneuver, started by `tirebench launch`:

- run A with ``--live 127.0.0.1:0 --live-wait``: two viewers (``foxglove_viewer``,
  the Foxglove protocol over the `websockets` package) connect before it
  starts — one reads the plant state, one subscribes to everything and never
  reads again;
- run B without a live view.

The reading viewer's messages are decoded with `rosbags` from the schema the
server advertised and compared with run A's bag step by step (values, and the
CDR bytes themselves); the two bags are compared signal for signal: a viewer
that stops reading does not change the run.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import numpy as np
import pytest
from foxglove_viewer import FoxgloveViewer

pytestmark = pytest.mark.ros

PLANT_STATE = "/tirebench/plant_state"
BENCH_TOPICS = [
    PLANT_STATE,
    "/tirebench/reference",
    "/tirebench/motor_command",
    "/tirebench/controller_state",
]


def _launch(node_launcher, short_maneuver_file: Path, run_dir: Path, *extra: str, name: str):
    from tirebench_bringup.node_process import find_executable

    tirebench = find_executable("tirebench_bringup", "tirebench")
    return node_launcher.run_command(
        name,
        [
            str(tirebench),
            "launch",
            "--maneuver",
            "short_ramp",
            "--maneuver-set",
            str(short_maneuver_file),
            "--params",
            "bench",
            "--controller",
            "backstepping",
            "--record",
            str(run_dir / "bag"),
            "--run-dir",
            str(run_dir),
            *extra,
        ],
    )


def _wait_exit(process, timeout: float = 240.0) -> int:
    deadline = time.monotonic() + timeout
    while process.is_running() and time.monotonic() < deadline:
        time.sleep(0.1)
    code = process.wait(timeout=1.0)
    if code is None:
        process.stop()
    return process.returncode


@pytest.fixture(scope="module")
def runs(tmp_path_factory, ros_env, short_maneuver_file):
    """(run A's directory, its launch output, the two viewers, run B's directory)."""
    from conftest import NodeLauncher

    launcher = NodeLauncher(ros_env, tmp_path_factory.mktemp("live_logs"))
    reading = stalled = None
    try:
        run_a = tmp_path_factory.mktemp("live_run")
        process = _launch(
            launcher,
            short_maneuver_file,
            run_a,
            "--live",
            "127.0.0.1:0",
            "--live-wait",
            "60",
            name="launch_live",
        )
        deadline = time.monotonic() + 90
        url = None
        while url is None and process.is_running() and time.monotonic() < deadline:
            found = re.search(r"live view: (ws://127\.0\.0\.1:\d+)", process.log_text())
            url = found.group(1) if found else None
            time.sleep(0.1)
        assert url is not None, process.log_text()[-3000:]
        stalled = FoxgloveViewer(url, topics=None, read=False).start()
        reading = FoxgloveViewer(url, topics=[PLANT_STATE]).start()
        assert stalled.wait_subscribed(30) and reading.wait_subscribed(30)
        assert reading.error is None and stalled.error is None, (reading.error, stalled.error)
        assert _wait_exit(process) == 0, process.log_text()[-3000:]
        output_a = process.log_text()
        time.sleep(0.5)  # what the server sent before it stopped
        reading.stop()
        stalled.stop()

        run_b = tmp_path_factory.mktemp("plain_run")
        process = _launch(launcher, short_maneuver_file, run_b, name="launch_plain")
        assert _wait_exit(process) == 0, process.log_text()[-3000:]
        return run_a, output_a, reading, stalled, run_b
    finally:
        for viewer in (reading, stalled):
            if viewer is not None:
                viewer.stop()
        launcher.stop_all()


def _live_counts(run_dir: Path, topic: str) -> dict[str, int]:
    """The live view's per-topic counts from its exit summary (its log)."""
    text = (run_dir / "logs" / "live_view.log").read_text()
    match = re.search(
        re.escape(topic) + r": received (\d+), served (\d+), decimated (\d+), unwatched (\d+), "
        r"missed (\d+)",
        text,
    )
    assert match is not None, text[-2000:]
    return dict(
        zip(
            ("received", "served", "decimated", "unwatched", "missed"),
            map(int, match.groups()),
            strict=True,
        )
    )


def test_viewer_speaks_the_sdk_protocol_and_gets_the_ros2_schema(runs):
    from tirebench_bag.message_definitions import full_definition_text

    _, output, reading, stalled, _ = runs
    assert reading.subprotocol == "foxglove.sdk.v1"
    channel = reading.channels[PLANT_STATE]
    assert channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg"
    assert channel["schemaName"] == "tirebench_msgs/msg/PlantState"
    assert channel["schema"] == full_definition_text(
        "tirebench_msgs/msg/PlantState"
    )  # the bag's schema text
    assert set(BENCH_TOPICS) <= set(stalled.channels)
    assert "a viewer subscribed: starting" in output


def test_live_plant_states_equal_the_bag_step_for_step(runs):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from tirebench_bag.loader import load_bag, read_raw
    from tirebench_bag.run_metadata import step_reader

    run_a, _, reading, _, _ = runs
    channel = reading.channels[PLANT_STATE]
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(channel["schema"], channel["schemaName"]))
    live = {}
    for received in reading.messages:
        assert received.topic == PLANT_STATE
        message = store.deserialize_cdr(received.data, channel["schemaName"])
        live[int(message.step)] = (message, received.data)

    bag = load_bag(run_a / "bag").topic(PLANT_STATE)
    steps = bag["step"].astype(int)
    counts = _live_counts(run_a, PLANT_STATE)
    # The reading viewer got every message the live view served (it subscribed before the run),
    # and the live view served every step it did not report missed.
    assert len(live) == len(reading.messages) == counts["served"]
    assert counts["received"] == counts["served"] + counts["unwatched"] + counts["decimated"]
    assert len(steps) - len(set(steps) & set(live)) == counts["missed"]
    assert len(live) >= 0.9 * len(steps), (len(live), len(steps))
    row_of = {int(k): index for index, k in enumerate(steps)}
    fields = [
        "tire_speed",
        "roller_speed",
        "current",
        "commanded_voltage",
        "applied_voltage",
        "roller_surface_speed",
        "slip_velocity",
        "slip_ratio",
        "friction_coefficient",
        "normal_load",
        "mean_bristle_deflection",
        "timed_out_steps",
        "clipped_commands",
        "rejected_commands",
    ]
    for step, (message, _) in live.items():
        row = row_of[step]
        for name in fields:
            assert getattr(message, name) == bag[name][row], (step, name)
        assert message.header.stamp.sec == bag["header.stamp.sec"][row], step
        assert message.header.stamp.nanosec == bag["header.stamp.nanosec"][row], step
    # The CDR bytes are the bag's, unchanged.
    raw = read_raw(run_a / "bag", [PLANT_STATE])
    definition = raw.channels[PLANT_STATE].schema_text
    read_step = step_reader("tirebench_msgs/msg/PlantState", definition)
    recorded = {read_step(m.data): bytes(m.data) for m in raw.messages}
    assert all(recorded[step] == data for step, (_, data) in live.items())


def test_a_viewer_that_stops_reading_does_not_change_the_run(runs):
    from tirebench_bag.loader import load_bag

    run_a, output, _, stalled, run_b = runs
    assert not stalled.messages  # it never read a message
    with_viewer, without = load_bag(run_a / "bag"), load_bag(run_b / "bag")
    for topic in BENCH_TOPICS:
        a, b = with_viewer.topic(topic), without.topic(topic)
        assert len(a) == len(b) > 500, topic
        assert set(a.fields) == set(b.fields), topic
        for name in a.fields:
            if name in ("run_id", "sample_token", "mac"):
                continue  # each launch is a run of its own (own key), each sample its own token
            # (NaN where a signal is undefined, e.g. the error after the last reference sample)
            assert np.array_equal(a[name], b[name], equal_nan=a[name].dtype.kind == "f"), (
                topic,
                name,
            )
    last = with_viewer.topic(PLANT_STATE)
    assert last["timed_out_steps"][-1] == 0 and last["rejected_commands"][-1] == 0
    assert "run finished" in output and "timeouts 0" in output
    # The live view served the stalled viewer every bench topic throughout the run.
    for topic in BENCH_TOPICS:
        counts = _live_counts(run_a, topic)
        assert counts["served"] >= 0.9 * len(with_viewer.topic(topic)), (topic, counts)
    assert re.search(r"live view: served \d+ of \d+ messages", output)


def test_replay_serves_the_bag_with_its_schemas_and_bytes(node_launcher, synthetic_bag):
    """``tirebench replay --live``: a viewer gets the recorded bytes, decimated by bench time."""
    import sys

    bag = synthetic_bag(steps=300)  # 1 ms steps
    process = node_launcher.run_command(
        "replay_live",
        [
            sys.executable,
            "-m",
            "tirebench_bringup.cli",
            "replay",
            str(bag),
            "--clock",
            "sim",
            "--rate",
            "2",
            "--live",
            "127.0.0.1:0",
            "--live-rate",
            "100",
            "--live-wait",
            "30",
        ],
    )
    deadline = time.monotonic() + 30
    url = None
    while url is None and time.monotonic() < deadline:
        found = re.search(r"live view on (ws://127\.0\.0\.1:\d+)", process.log_text())
        url = found.group(1) if found else None
        time.sleep(0.05)
    assert url is not None, process.log_text()
    viewer = FoxgloveViewer(url, topics=[PLANT_STATE, "/tirebench/reference"]).start()
    try:
        assert viewer.wait_subscribed(20) and viewer.error is None, viewer.error
        assert _wait_exit(process, 60) == 0, process.log_text()
        time.sleep(0.3)
    finally:
        viewer.stop()
    written = synthetic_bag.written[bag]
    for topic in (PLANT_STATE, "/tirebench/reference"):
        # the bag's schema text, as recorded
        from tirebench_bag.loader import read_raw

        assert (
            viewer.channels[topic]["schema"] == read_raw(bag, [topic]).channels[topic].schema_text
        )
        expected = [
            data for t, step, _, data in written if t == topic and step % 10 == 0
        ]  # 100 Hz of 1 kHz
        assert [m.data for m in viewer.messages if m.topic == topic] == expected, topic
    assert re.search(r"live view served 60 of \d+ messages", process.log_text()), (
        process.log_text()[-1000:]
    )


def test_the_live_view_reports_its_counts_on_diagnostics(runs):
    """The recorder kept /diagnostics: the live view's status names its address and counts."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from tirebench_bag.loader import read_raw
    from tirebench_bringup.live_view_node import DIAGNOSTIC_NAME

    run_a, output, _, _, _ = runs
    url = re.search(r"live view: (ws://127\.0\.0\.1:\d+)", output).group(1)
    raw = read_raw(run_a / "bag", ["/diagnostics"])
    channel = raw.channels["/diagnostics"]
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(channel.schema_text, channel.schema_name))
    reports = [
        {kv.key: kv.value for kv in status.values}
        for message in raw.messages
        for status in store.deserialize_cdr(bytes(message.data), channel.schema_name).status
        if status.name == DIAGNOSTIC_NAME
    ]
    assert reports, "no live view status in the recorded /diagnostics"
    for values in reports:
        assert values["url"] == url
        counts = {
            key: int(values[key])
            for key in (
                "received",
                "served",
                "decimated",
                "unwatched",
                "missed",
                "viewer_overflows",
                "viewers",
            )
        }
        assert counts["received"] == counts["served"] + counts["decimated"] + counts["unwatched"]


def test_a_stopped_live_view_never_holds_up_a_reliable_publisher(node_launcher, graph):
    """The live view's reader is best effort: frozen (SIGSTOP), it neither blocks nor delays the
    bench's
    RELIABLE + KEEP_ALL publisher, and what it lost meanwhile is counted as missed."""
    import signal

    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.duration import Duration

    from tirebench_bringup.live_view_node import DIAGNOSTIC_NAME
    from tirebench_msgs.msg import PlantState
    from tirebench_node.topics import BENCH_QOS

    node = node_launcher.run_node(
        "tirebench_bringup",
        "live_view_node",
        "-p",
        "port:=0",
        "-p",
        "queue_depth:=100",
        "-p",
        "topics:=[plant_state]",
    )
    received = []
    graph.node.create_subscription(
        DiagnosticArray,
        "/diagnostics",
        lambda array: received.extend(
            {kv.key: kv.value for kv in s.values} for s in array.status if s.name == DIAGNOSTIC_NAME
        ),
        10,
    )
    publisher = graph.node.create_publisher(PlantState, PLANT_STATE, BENCH_QOS)
    assert graph.wait_for(lambda: publisher.get_subscription_count() >= 1, 30), node.log_text()
    # Steps until the live view has taken some (its 1 Hz report says so): reader and writer have
    # matched.
    step, deadline = 0, time.monotonic() + 30
    while not any(int(r["received"]) >= 1 for r in received):
        assert time.monotonic() < deadline, node.log_text()
        publisher.publish(PlantState(step=step))
        step += 1
        graph.spin(0.01)
    before = step
    node.signal_group(signal.SIGSTOP)
    try:
        for step in range(before, before + 3000):
            publisher.publish(PlantState(step=step))
        # Nothing waits for the frozen reader: every sample is acknowledged by all reliable readers
        # (none).
        assert publisher.wait_for_all_acked(Duration(seconds=2.0))
    finally:
        node.signal_group(signal.SIGCONT)
    graph.spin(0.5)
    # A frozen reader's transport keeps the oldest of what came and drops the rest; step gaps are
    # counted when a later step arrives, as the next steps of a running bench do.
    for step in range(before + 3000, before + 3010):
        publisher.publish(PlantState(step=step))
        graph.spin(0.02)
    graph.spin(1.0)
    assert node.stop() == 0
    counts = re.search(
        re.escape(PLANT_STATE) + r": received (\d+), served 0, decimated 0, unwatched (\d+), "
        r"missed (\d+)",
        node.log_text(),
    )
    assert counts is not None, node.log_text()
    taken, unwatched, missed = map(int, counts.groups())
    # Every step from the first one it took to the last one is either taken or counted as missed.
    assert taken == unwatched and 3000 <= taken + missed <= before + 3010, (taken, missed, before)
    assert missed >= 2000, (taken, missed)  # of 3000 sent while it was frozen
