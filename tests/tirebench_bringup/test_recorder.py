"""The recorder node over DDS: every message, in order, equal values, counts, metadata, signals."""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk

from tirebench_bag import TruncatedBagWarning, load_bag
from tirebench_bringup.info import info_lines
from tirebench_bringup.node_process import wait_until

pytestmark = pytest.mark.ros

STEPPED = [
    "/tirebench/plant_state",
    "/tirebench/reference",
    "/tirebench/motor_command",
    "/tirebench/controller_state",
]
PUBLISHER_SCRIPT = Path(__file__).resolve().parent / "bench_stream_publisher.py"
BENCH_YAML = (
    Path(__file__).resolve().parents[2]
    / "tirebench_model"
    / "tirebench_model"
    / "parameter_sets"
    / "bench.yaml"
)


def start_recorder(node_launcher, output: Path, *params: str, name: str = "recorder"):
    return node_launcher.run_node(
        "tirebench_bringup", "recorder_node", "-p", f"output:={output}", *params, name=name
    )


def start_publisher(node_launcher, *args: str, name: str = "publisher"):
    return node_launcher.run_command(name, [sys.executable, str(PUBLISHER_SCRIPT), *args])


def wait_recording(graph, topics=STEPPED, timeout: float = 20.0) -> None:
    for topic in topics:
        assert graph.wait_for_endpoints(topic, subscribers=1, timeout=timeout), (
            f"recorder never subscribed {topic}"
        )


def test_recorded_stream_is_complete_ordered_and_equal(node_launcher, graph, tmp_path, stream):
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "run"
    steps = 1000
    # 1 kHz steps, five messages each: the bench's lockstep stream (/clock included).
    skipped = (400, 401, 700)  # never published: counted as missed by their step numbers
    publisher = start_publisher(
        node_launcher,
        "--steps",
        str(steps),
        "--rate",
        "1000",
        "--frame-id",
        "bench",
        "--hold",
        *[a for k in skipped for a in ("--skip", str(k))],
    )
    assert graph.wait_for_topic(
        "/tirebench/plant_state", "tirebench_msgs/msg/PlantState", timeout=20
    )
    recorder = start_recorder(
        node_launcher,
        bag,
        "-p",
        "parameter_set:=bench",
        "-p",
        "controller:=backstepping",
        "-p",
        "gains:=slip_gain=50,current_gain=500",
        "-p",
        "maneuver:=synthetic",
        "-p",
        "notes:=['tire=slick 100 mm', 'surface=steel roller', 'operator=ana']",
    )
    assert wait_until(lambda: "published" in publisher.log_text().split("publishing", 1)[-1], 60), (
        publisher.log_text()
    )
    hashes = {t: str(graph.publishers(t)[0].topic_type_hash) for t in STEPPED}
    assert recorder.stop() == 0, recorder.log_text()

    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    custom = info["custom_data"]
    counts = yaml.safe_load(custom["tirebench.counts"])
    published = steps - len(skipped)
    assert {t: c["received"] for t, c in counts.items() if c["received"]} == {
        t: published for t in [*STEPPED, "/clock"]
    }, counts
    assert counts["/diagnostics"]["received"] == 0  # subscribed, nobody published
    assert info["message_count"] == 5 * published
    for topic in STEPPED:
        assert counts[topic] == {
            "received": published,
            "missed": len(skipped),
            "out_of_order": 0,
            "first_step": 0,
            "last_step": steps - 1,
            "out_of_range": 0,
            "repeated": 0,
            "foreign_run": 0,
        }
    assert custom["tirebench.messages_missed"] == str(4 * len(skipped))
    assert custom["tirebench.closed_by"] == "SIGINT"
    assert custom["tirebench.parameter_set"] == "bench"
    assert custom["tirebench.parameter_set_yaml"] == BENCH_YAML.read_text()
    assert yaml.safe_load(custom["tirebench.notes"]) == {
        "tire": "slick 100 mm",
        "surface": "steel roller",
        "operator": "ana",
    }
    assert yaml.safe_load(custom["tirebench.gains"]) == {"slip_gain": 50, "current_gain": 500}
    assert (
        custom["tirebench.controller"] == "backstepping"
        and custom["tirebench.maneuver"] == "synthetic"
    )
    assert "tirebench_bringup" in custom["tirebench.software_version"]
    topics = {
        t["topic_metadata"]["name"]: t["topic_metadata"] for t in info["topics_with_message_count"]
    }
    for topic in STEPPED:
        assert (
            topics[topic]["type_description_hash"] == hashes[topic]
        )  # as the publisher's endpoint says
        (offered,) = topics[topic]["offered_qos_profiles"]
        # DDS discovery does not carry the history policy: rmw reports it unknown (as in rosbag2's
        # bags).
        assert offered["history"] in ("unknown", "keep_all")
        assert (offered["reliability"], offered["durability"]) == ("reliable", "volatile")

    # rosbags: every message, in order, the published values.
    last = steps - 1
    expected = {
        "/tirebench/plant_state": stream.plant_values,
        "/tirebench/reference": lambda k: stream.reference_values(k, last),
        "/tirebench/motor_command": stream.command_values,
        "/tirebench/controller_state": stream.controller_values,
    }
    seen = {topic: [] for topic in [*STEPPED, "/clock"]}
    with AnyReader([bag]) as reader:
        for connection, _timestamp, raw in reader.messages():
            message = reader.deserialize(raw, connection.msgtype)
            if connection.topic == "/clock":
                seen["/clock"].append(message.clock.sec * 10**9 + message.clock.nanosec)
                continue
            seen[connection.topic].append(message.step)
            assert message.header.frame_id == "bench"
            stamp = message.header.stamp.sec * 10**9 + message.header.stamp.nanosec
            assert stamp == stream.stamp_ns(message.step)
            for name, value in expected[connection.topic](message.step).items():
                assert getattr(message, name) == value, (connection.topic, message.step, name)
    kept = [k for k in range(steps) if k not in skipped]
    for topic in STEPPED:
        assert seen[topic] == kept, topic
    assert seen["/clock"] == [stream.stamp_ns(k) for k in kept]

    # mcap library: log_time is the receive time, publish_time the header stamp.
    with open(bag / "run_0.mcap", "rb") as file:
        reader = make_reader(file)
        start = reader.get_summary().statistics.message_start_time
        rows = [
            (c.topic, m.log_time, m.publish_time)
            for _, c, m in reader.iter_messages(log_time_order=False)
        ]
    plant = [r for r in rows if r[0] == "/tirebench/plant_state"]
    assert [p for _, _, p in plant] == [stream.stamp_ns(k) for k in kept]
    assert all(abs(log - time.time_ns()) < 600e9 for _, log, _ in plant)
    assert all(
        b[1] >= a[1] for a, b in zip(rows, rows[1:], strict=False)
    )  # file order is receive order
    assert start == rows[0][1]


def test_sigterm_closes_the_bag_completely(node_launcher, graph, tmp_path):
    bag = tmp_path / "term"
    recorder = start_recorder(node_launcher, bag, "-p", "flush_period:=0.2")
    start_publisher(node_launcher, "--steps", "20000", "--rate", "2000")
    wait_recording(graph)
    assert wait_until(lambda: bag.exists() and (bag / "term_0.mcap").stat().st_size > 30_000, 30)
    recorder.signal_group(signal.SIGTERM)
    assert recorder.wait(15) == 0, recorder.log_text()
    loaded = load_bag(bag)
    assert loaded.complete and loaded.info.custom_data["tirebench.closed_by"] == "SIGTERM"
    steps = loaded.topic("/tirebench/plant_state")["step"].tolist()
    assert len(steps) > 100 and steps == list(range(steps[0], steps[0] + len(steps)))
    assert loaded.counts.topics["/tirebench/plant_state"].received == len(steps)


def test_sigkill_leaves_a_bag_recoverable_up_to_its_last_chunk(node_launcher, graph, tmp_path):
    from tirebench_bringup import recover

    bag = tmp_path / "killed"
    recorder = start_recorder(
        node_launcher, bag, "-p", "flush_period:=0.2", "-p", "parameter_set:=bench"
    )
    start_publisher(node_launcher, "--steps", "20000", "--rate", "2000")
    wait_recording(graph)
    mcap_file = bag / "killed_0.mcap"
    assert wait_until(lambda: mcap_file.exists() and mcap_file.stat().st_size > 100_000, 30)
    recorder.signal_group(signal.SIGKILL)
    recorder.wait(10)
    assert not (bag / "metadata.yaml").exists()

    in_chunks = 0
    with open(mcap_file, "rb") as stream:  # the complete chunks, counted by the mcap library
        try:
            for record in StreamReader(stream, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    in_chunks += sum(isinstance(r, Message) for r in breakup_chunk(record))
        except Exception:  # noqa: BLE001 (the file ends inside a record)
            pass
    with pytest.warns(TruncatedBagWarning, match="tirebench recover"):
        loaded = load_bag(bag)
    assert in_chunks > 0 and loaded.message_count == in_chunks
    assert loaded.run.parameter_set == "bench"  # written before the first chunk
    assert f"readable: {in_chunks} messages in the complete chunks" in "\n".join(info_lines(bag))
    steps = loaded.topic("/tirebench/plant_state")["step"].tolist()
    assert steps == list(range(steps[0], steps[0] + len(steps)))

    assert recover.main([str(bag)]) == 0
    repaired = load_bag(tmp_path / "killed_recovered")
    assert repaired.complete and repaired.message_count == in_chunks


def test_record_command_stops_on_done(node_launcher, graph, tmp_path):
    bag = tmp_path / "done"
    recorder = node_launcher.run_command(
        "record",
        [
            sys.executable,
            "-m",
            "tirebench_bringup.cli",
            "record",
            "-o",
            str(bag),
            "--all-topics",
            "--max-bag-duration",
            "0.1",
            "--stop-on-done",
            "--note",
            "tire=slick",
            "--note",
            "first run of the day",
            "--gains",
            "{slip_gain: 40}",
        ],
    )
    # --all-topics: subscribed once the publisher appears (the publisher waits for that).
    start_publisher(
        node_launcher,
        "--steps",
        "400",
        "--rate",
        "1000",
        "--no-clock",
        "--topics",
        "plant_state",
        "reference",
    )
    assert recorder.wait(30) == 0, recorder.log_text()
    loaded = load_bag(bag)
    assert loaded.complete and loaded.info.custom_data["tirebench.closed_by"] == "maneuver done"
    assert loaded.topic("/tirebench/reference")["done"].tolist() == [False] * 399 + [True]
    assert loaded.topic("/tirebench/plant_state")["step"].tolist() == list(range(400))
    assert len(loaded.files) >= 3 and all(
        f.complete for f in loaded.files
    )  # 0.4 s split every 0.1 s
    assert loaded.run.notes == {"tire": "slick", "note": "first run of the day"}
    assert loaded.run.gains == {"slip_gain": 40}


def test_parameter_values_rcl_would_refuse_are_passed_as_strings():
    from tirebench_bringup.recording.command_line import quote_parameters
    from tirebench_bringup.recording.settings import parse_gains

    rules = [
        "--params-file",
        "x.yaml",
        "-p",
        "notes:=tirebench demo: simulated bench",
        "-p",
        "notes:=",
        "-p",
        "gains:={slip_gain: 40}",
        "-p",
        "topics:=['plant_state', 'reference']",
        "-p",
        "chunk_size:=4096",
        "-p",
        "maneuver:=it's",
    ]
    assert quote_parameters(rules) == [
        "--params-file",
        "x.yaml",
        "-p",
        "notes:='tirebench demo: simulated bench'",
        "-p",
        "notes:=''",
        "-p",
        "gains:='{slip_gain: 40}'",
        "-p",
        "topics:=['plant_state', 'reference']",
        "-p",
        "chunk_size:=4096",
        "-p",
        "maneuver:=it's",
    ]
    assert parse_gains("{slip_gain: 40}") == {"slip_gain": 40} == parse_gains("slip_gain=40")
    with pytest.raises(ValueError, match="YAML mapping"):
        parse_gains("slip gain 40")


def test_a_bogus_step_in_a_recorded_run_is_out_of_range_not_missed(node_launcher, graph, tmp_path):
    """Two recorders of one stream with a MotorCommand(step=2**64-1) in it: one that learns
    no run (the stream is run 0), one told another run's id (everything is foreign to it)."""
    steps, skipped = 600, (200, 201, 450)
    publisher = start_publisher(
        node_launcher,
        "--steps",
        str(steps),
        "--rate",
        "2000",
        "--hold",
        "--wait-subscribers",
        "2",
        "--bogus-command-after",
        "300",
        *[a for k in skipped for a in ("--skip", str(k))],
    )
    assert graph.wait_for_topic(
        "/tirebench/plant_state", "tirebench_msgs/msg/PlantState", timeout=20
    )
    plain = start_recorder(node_launcher, tmp_path / "plain", name="plain")
    other_run = start_recorder(
        node_launcher, tmp_path / "other", "-p", "run_id:='00000000000000ab'", name="other_run"
    )
    assert wait_until(lambda: "published" in publisher.log_text().split("publishing", 1)[-1], 60), (
        publisher.log_text()
    )
    assert plain.stop() == 0, plain.log_text()
    assert other_run.stop() == 0, other_run.log_text()

    def custom_data(bag: Path) -> dict:
        return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"][
            "custom_data"
        ]

    custom = custom_data(tmp_path / "plain")
    counts = yaml.safe_load(custom["tirebench.counts"])
    assert counts["/tirebench/motor_command"] == {
        "received": steps - len(skipped) + 1,
        "missed": len(skipped),
        "out_of_order": 0,
        "first_step": 0,
        "last_step": steps - 1,
        "out_of_range": 1,
        "repeated": 0,
        "foreign_run": 0,
    }
    assert counts["/tirebench/plant_state"]["missed"] == len(skipped)
    assert custom["tirebench.messages_missed"] == str(4 * len(skipped))
    # The stream's run 0 names no run: the bag carries the recording's own identity (one run per
    # bag).
    assert len(custom["tirebench.run_id"]) == 16 and int(custom["tirebench.run_id"], 16) != 0

    custom = custom_data(tmp_path / "other")
    assert custom["tirebench.run_id"] == "00000000000000ab"
    counts = yaml.safe_load(custom["tirebench.counts"])
    # The stream's messages carry run 0, not this recorder's run: all foreign, none sequenced.
    assert counts["/tirebench/plant_state"]["foreign_run"] == steps - len(skipped)
    assert counts["/tirebench/motor_command"]["foreign_run"] == steps - len(skipped) + 1
    assert counts["/tirebench/motor_command"]["missed"] == 0
