"""The live view's server without a ROS graph: decimation, counts, a stalled viewer, options, the
layout.

A viewer (``foxglove_viewer``, the Foxglove WebSocket protocol over the
`websockets` package) talks to a :class:`LiveServer` fed with serialized
``PlantState`` messages.
"""

from __future__ import annotations

import json
import os
import re
import time
from pathlib import Path

import pytest
from foxglove_viewer import FoxgloveViewer

from tirebench_bringup.live_server import LiveServer, LiveViewError, check_rate, parse_address

PLANT_STATE = "/tirebench/plant_state"
PLANT_TYPE = "tirebench_msgs/msg/PlantState"


def plant_state_bytes(step: int, period_ns: int = 1_000_000) -> bytes:
    from rclpy.serialization import serialize_message

    from tirebench_msgs.msg import PlantState

    message = PlantState(step=step, tire_speed=0.5 * step, current=-step / 7.0)
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(step * period_ns, 1_000_000_000)
    return serialize_message(message)


@pytest.fixture
def server():
    servers = []

    def make(**options) -> LiveServer:
        servers.append(LiveServer("127.0.0.1", 0, **options))
        return servers[-1]

    yield make
    for live in servers:
        live.stop()


def _plant_topic(live: LiveServer):
    from tirebench_bag.message_definitions import full_definition_text

    return live.add_topic(PLANT_STATE, PLANT_TYPE, full_definition_text(PLANT_TYPE))


def _wait_until(predicate, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


def test_decimation_keeps_one_message_per_interval_of_bench_time(server):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    live = server(rate=100.0)  # 1 kHz stamps -> every 10th step
    topic = _plant_topic(live)
    topic.offer(plant_state_bytes(0))  # before any viewer: not served
    viewer = FoxgloveViewer(live.url, topics=[PLANT_STATE]).start()
    try:
        assert viewer.wait_subscribed(10) and viewer.error is None
        assert _wait_until(lambda: live.subscribers(PLANT_STATE) == 1)
        for step in range(1, 1000):
            topic.offer(plant_state_bytes(step))
        assert _wait_until(lambda: len(viewer.messages) >= 99)
        time.sleep(0.2)
    finally:
        viewer.stop()
    channel = viewer.channels[PLANT_STATE]
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(channel["schema"], channel["schemaName"]))
    steps = [int(store.deserialize_cdr(m.data, PLANT_TYPE).step) for m in viewer.messages]
    # Step 0 opened the first 10 ms interval (unwatched); then 10, 20, ..., 990 open the next ones.
    assert steps == list(range(10, 1000, 10))
    assert topic.counts.as_dict() == {
        "received": 1000,
        "served": 99,
        "decimated": 900,
        "unwatched": 1,
        "missed": 0,
    }


def test_step_gaps_are_counted_as_missed(server):
    live = server()
    topic = _plant_topic(live)
    for step in (0, 1, 2, 5, 6, 10):
        topic.offer(plant_state_bytes(step))
    assert topic.counts.missed == 2 + 3
    assert topic.counts.received == 6 and topic.counts.unwatched == 6  # nobody watching


def test_a_stalled_viewer_loses_its_oldest_messages_and_never_blocks_the_feeder(server):
    live = server(backlog=16)
    topic = _plant_topic(live)
    stalled = FoxgloveViewer(live.url, topics=[PLANT_STATE], read=False).start()
    try:
        assert stalled.wait_subscribed(10) and stalled.error is None
        assert _wait_until(lambda: live.subscribers(PLANT_STATE) == 1)
        data = plant_state_bytes(1)
        count = 60_000  # ~13 MB: more than the sockets buffer, so the viewer's outbox overflows
        for _ in range(count):
            assert topic.offer(data)  # each call returns: served, whatever the viewer does
        assert _wait_until(lambda: live.viewer_overflows >= 1), (
            "the SDK never reported a full outbox"
        )
    finally:
        stalled.stop()
    assert topic.counts.served == count
    assert live.totals()["viewer_overflows"] == live.viewer_overflows >= 1
    assert re.search(r"viewer outbox full [1-9]\d* time", live.summary())


def test_addresses_and_rates():
    assert parse_address("8765") == ("127.0.0.1", 8765)
    assert parse_address("0.0.0.0:9000") == ("0.0.0.0", 9000)
    assert parse_address("[::1]:9000") == ("::1", 9000)
    assert parse_address("localhost:8765") == ("localhost", 8765)
    for bad in ("", "port", "127.0.0.1:", "1:99999", "host:-1", "1:2:3", "bad_host!:80"):
        with pytest.raises(LiveViewError, match="live view"):
            parse_address(bad)
    assert check_rate(0) == 0.0 and check_rate("50") == 50.0
    for bad in (-1, "fast", float("nan"), float("inf")):
        with pytest.raises(LiveViewError, match="rate"):
            check_rate(bad)


def test_a_busy_port_is_a_one_line_error(server):
    live = server()
    with pytest.raises(LiveViewError, match=f"cannot listen on 127.0.0.1:{live.port}"):
        LiveServer("127.0.0.1", live.port)


def _layout_paths(config: dict) -> list[str]:
    paths = [series["value"] for series in config.get("paths", [])]
    if "xAxisPath" in config:
        paths.append(config["xAxisPath"]["value"])
    if "topicPath" in config:
        paths.append(config["topicPath"])
    return paths


def _panel_ids(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _panel_ids(node["first"]) + _panel_ids(node["second"])


def test_the_shipped_layout_plots_fields_that_exist():
    """Every message path of the layout names a field of the type its topic carries."""
    from ament_index_python.packages import get_package_share_directory

    from tirebench_bag.message_definitions import full_definition_text, parse_schema
    from tirebench_node.topics import TOPIC_TYPES

    installed = (
        Path(get_package_share_directory("tirebench_bringup")) / "layouts" / "tirebench_live.json"
    )
    source = (
        Path(__file__).resolve().parents[2]
        / "tirebench_bringup"
        / "tirebench_bringup"
        / "layouts"
        / "tirebench_live.json"
    )
    assert installed.read_text() == source.read_text()
    layout = json.loads(installed.read_text())
    assert sorted(_panel_ids(layout["layout"])) == sorted(layout["configById"])
    types = {f"/tirebench/{name}": type_name for name, type_name in TOPIC_TYPES.items()}
    plotted = set()
    for panel, config in layout["configById"].items():
        for path in _layout_paths(config):
            topic, _, field_path = path.partition(".")
            definitions = parse_schema(types[topic], full_definition_text(types[topic]))
            definition = definitions[types[topic]]
            for name in filter(None, field_path.split(".")):
                field = next((f for f in definition.fields if f.name == name), None)
                assert field is not None, (
                    f"{panel}: {path}: no field {name!r} in {definition.type_name}"
                )
                definition = definitions.get(field.type_name, definition)
            plotted.add(path)
    # What the issue asks for: v, v_d, s, s_d, mu, mu_d, i, i*, V commanded/applied, mu-lambda,
    # fail-safe counters.
    assert {
        "/tirebench/plant_state.roller_surface_speed",
        "/tirebench/reference.roller_surface_speed",
        "/tirebench/plant_state.slip_velocity",
        "/tirebench/reference.slip_velocity",
        "/tirebench/plant_state.friction_coefficient",
        "/tirebench/reference.friction_coefficient",
        "/tirebench/plant_state.current",
        "/tirebench/controller_state.virtual_current",
        "/tirebench/plant_state.commanded_voltage",
        "/tirebench/plant_state.applied_voltage",
        "/tirebench/plant_state.slip_ratio",
        "/tirebench/plant_state.timed_out_steps",
        "/tirebench/plant_state.clipped_commands",
        "/tirebench/plant_state.rejected_commands",
    } <= plotted
    mu_lambda = layout["configById"]["Plot!mu_lambda"]
    assert mu_lambda["xAxisVal"] == "custom" and mu_lambda["xAxisPath"]["value"].endswith(
        ".slip_ratio"
    )


def test_launch_options_for_the_live_view(capsys, tmp_path):
    from tirebench_bringup import launcher

    for argv, message in (
        (["--live", "nope"], "expected [HOST:]PORT"),
        (["--live-rate", "5"], "need --live"),
        (["--live", "9000", "--live-rate", "-2"], "rate"),
        (["--live", "9000", "--live-wait", "-1"], "--live-wait"),
    ):
        assert launcher.main(argv) == launcher.EXIT_USAGE, argv
        error = capsys.readouterr().err.strip()
        assert message in error and len(error.splitlines()) == 1, (argv, error)
    config = launcher.config_from_args(
        launcher.build_parser().parse_args(
            ["--live", "9000", "--live-rate", "50", "--set", "live_view.backlog:=64"]
        )
    )
    assert (config.live, config.live_rate) == (("127.0.0.1", 9000), 50.0)
    launch = launcher.Launch(config)
    arguments = launch.node_arguments(launcher.LIVE_VIEW, tmp_path / "unused.yaml")
    assert "--params-file" not in arguments  # the live view takes no bench parameter set
    # It dies with its launcher like every node it starts (the lifeline, README "Run identity").
    assert [arguments[i + 1] for i in range(0, len(arguments), 2)] == [
        "host:='127.0.0.1'",
        "port:=9000",
        "rate:=50.0",
        f"lifeline:='{launcher.run_hex(launch.run_id)}'",
        f"lifeline_pid:={os.getpid()}",  # on this host: it also watches the launcher's process
        "backlog:=64",
    ]
