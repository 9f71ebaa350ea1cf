"""Conformance of written bags with the rosbag2 (Jazzy) layout, read by third-party tools.

``ros2 bag`` cannot run here, so the bag is checked against what rosbag2's
own code reads and writes (rosbag2_storage ``yaml.hpp``/``qos.cpp``,
rosbag2_storage_mcap ``mcap_storage.cpp``/``message_definition_cache.cpp``),
written down here independently of the writer, and read back with the
``mcap`` library and with ``rosbags``.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader

from tirebench_bag import BagError, BagWriter, load_bag

REQUIRED_V9 = {  # field -> type, as rosbag2's YAML decoder reads a version-9 metadata.yaml
    "version": int,
    "storage_identifier": str,
    "duration": dict,
    "starting_time": dict,
    "message_count": int,
    "topics_with_message_count": list,
    "relative_file_paths": list,
    "compression_format": str,
    "compression_mode": str,
    "files": list,
    "custom_data": dict,
    "ros_distro": str,
}
TOPIC_FIELDS = {
    "name": str,
    "type": str,
    "serialization_format": str,
    "offered_qos_profiles": list,
    "type_description_hash": str,
}
QOS_NAMES = {  # rmw_qos_*_policy_to_str
    "history": {"system_default", "keep_last", "keep_all", "unknown"},
    "reliability": {"system_default", "reliable", "best_effort", "best_available", "unknown"},
    "durability": {"system_default", "transient_local", "volatile", "best_available", "unknown"},
    "liveliness": {"system_default", "automatic", "manual_by_topic", "best_available", "unknown"},
}
DELIMITER = "=" * 80 + "\n"


def share_text(package: str, name: str) -> str:
    import sys

    return (Path(sys.prefix) / "share" / package / "msg" / f"{name}.msg").read_text()


def test_metadata_yaml_has_every_field_rosbag2_reads(synthetic_bag, stream_messages):
    bag = synthetic_bag(steps=300)
    document = yaml.safe_load((bag / "metadata.yaml").read_text())
    info = document["rosbag2_bagfile_information"]
    for key, kind in REQUIRED_V9.items():
        assert isinstance(info[key], kind), f"{key} should be {kind.__name__}, is {info[key]!r}"
    assert (
        info["version"] == 9
        and info["storage_identifier"] == "mcap"
        and info["ros_distro"] == "jazzy"
    )
    assert isinstance(info["duration"]["nanoseconds"], int)
    assert isinstance(info["starting_time"]["nanoseconds_since_epoch"], int)
    # MCAP compresses chunks itself: rosbag2 then leaves the bag-level compression empty.
    assert info["compression_format"] == "" and info["compression_mode"] == ""

    messages = stream_messages(300)
    log_times = [1_700_000_000_000_000_000 + i * 1_000_000 // 5 for i in range(len(messages))]
    assert info["message_count"] == len(messages)
    assert info["starting_time"]["nanoseconds_since_epoch"] == log_times[0]
    assert info["duration"]["nanoseconds"] == log_times[-1] - log_times[0]
    assert info["relative_file_paths"] == ["bag_0.mcap"] == [f["path"] for f in info["files"]]
    assert (bag / "bag_0.mcap").is_file()
    assert info["files"][0]["message_count"] == len(messages)

    counts = {}
    for topic, *_ in messages:
        counts[topic] = counts.get(topic, 0) + 1
    assert {
        t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]
    } == counts
    for entry in info["topics_with_message_count"]:
        meta = entry["topic_metadata"]
        for key, kind in TOPIC_FIELDS.items():
            assert isinstance(meta[key], kind), f"topic_metadata.{key} of {meta['name']}"
        assert meta["serialization_format"] == "cdr"
        assert re.fullmatch(r"RIHS01_[0-9a-f]{64}", meta["type_description_hash"])
        (profile,) = meta["offered_qos_profiles"]
        for policy, names in QOS_NAMES.items():
            assert profile[policy] in names
        assert profile["reliability"] == "reliable"
        assert profile["history"] == "keep_all"  # topics.BENCH_QOS, /clock included
        assert set(profile["deadline"]) == {"sec", "nsec"}


def test_mcap_records_are_those_rosbag2_writes(synthetic_bag):
    bag = synthetic_bag(steps=300)
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    with open(bag / "bag_0.mcap", "rb") as stream:
        reader = make_reader(stream)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == info["message_count"]
        assert summary.chunk_indexes and {c.compression for c in summary.chunk_indexes} == {"lz4"}
        assert all(c.message_index_offsets for c in summary.chunk_indexes)
        schemas = {s.name: s for s in summary.schemas.values()}
        plant = schemas["tirebench_msgs/msg/PlantState"]
        assert plant.encoding == "ros2msg"
        # The message definition with its dependencies, as message_definition_cache.cpp builds it.
        assert plant.data.decode() == (
            share_text("tirebench_msgs", "PlantState")
            + "\n"
            + DELIMITER
            + "MSG: std_msgs/Header\n"
            + share_text("std_msgs", "Header")
            + "\n"
            + DELIMITER
            + "MSG: builtin_interfaces/Time\n"
            + share_text("builtin_interfaces", "Time")
        )
        assert schemas["rosgraph_msgs/msg/Clock"].data.decode() == (
            share_text("rosgraph_msgs", "Clock")
            + "\n"
            + DELIMITER
            + "MSG: builtin_interfaces/Time\n"
            + share_text("builtin_interfaces", "Time")
        )
        stored = {
            t["topic_metadata"]["name"]: t["topic_metadata"]
            for t in info["topics_with_message_count"]
        }
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert set(channel.metadata) == {"offered_qos_profiles", "topic_type_hash"}
            assert (
                yaml.safe_load(channel.metadata["offered_qos_profiles"])
                == stored[channel.topic]["offered_qos_profiles"]
            )
            assert (
                channel.metadata["topic_type_hash"]
                == stored[channel.topic]["type_description_hash"]
            )
            assert summary.schemas[channel.schema_id].name == stored[channel.topic]["type"]
        records = {m.name: m.metadata for m in reader.iter_metadata()}
        assert yaml.safe_load(records["rosbag2"]["serialized_metadata"]) == info


def test_mcap_library_reads_every_message_in_order(synthetic_bag, stream_messages):
    bag = synthetic_bag(steps=400)
    expected = synthetic_bag.written[bag]
    with open(bag / "bag_0.mcap", "rb") as stream:
        got = [
            (channel.topic, message.publish_time, bytes(message.data))
            for _, channel, message in make_reader(stream).iter_messages(log_time_order=True)
        ]
    assert got == [(topic, stamp, data) for topic, _, stamp, data in expected]


def test_rosbags_reads_the_bag_with_equal_values(synthetic_bag, stream):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader

    bag = synthetic_bag(steps=200)
    with AnyReader([bag]) as reader:
        plant = [
            reader.deserialize(raw, c.msgtype)
            for c, _, raw in reader.messages()
            if c.topic == "/tirebench/plant_state"
        ]
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert [m.step for m in plant] == list(range(200))
    for message in plant:
        for name, value in stream.plant_values(message.step).items():
            assert getattr(message, name) == value, name
    assert qos["/tirebench/plant_state"][0].history.name == "KEEP_ALL"
    with Reader(bag) as reader:
        assert reader.message_count == 5 * 200
        assert reader.ros_distro == "jazzy"


def test_split_by_size_and_duration(synthetic_bag, stream_messages):
    from rosbags.highlevel import AnyReader

    by_size = synthetic_bag("sized", steps=1500, chunk_size=16_000, max_file_size=60_000)
    info = yaml.safe_load((by_size / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert len(info["relative_file_paths"]) >= 3
    assert info["relative_file_paths"] == [
        f"sized_{i}.mcap" for i in range(len(info["relative_file_paths"]))
    ]
    assert sum(f["message_count"] for f in info["files"]) == info["message_count"] == 5 * 1500
    for name in info["relative_file_paths"]:
        with open(by_size / name, "rb") as stream:
            summary = make_reader(stream).get_summary()
        # Each file is a complete, self-contained MCAP (its own schemas and channels).
        assert summary is not None and len(summary.channels) == 5
    with AnyReader([by_size]) as reader:
        got = [bytes(raw) for _, _, raw in reader.messages()]
    assert got == [data for *_, data in synthetic_bag.written[by_size]]

    # 1500 steps at 1 ms of log time each, split every 0.4 s: 4 files, each carrying the run
    # identity
    # (the loader reads a multi-file bag only if its files show they are one run).
    from tirebench_bag import RunMetadata

    by_time = synthetic_bag(
        "timed",
        steps=1500,
        max_file_duration=0.4,
        run=RunMetadata(parameter_set="bench", run_id="00c0ffee00c0ffee"),
    )
    info = yaml.safe_load((by_time / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert len(info["files"]) == 4
    assert all(f["duration"]["nanoseconds"] < 400_000_000 for f in info["files"])
    assert load_bag(by_time).topic("/tirebench/plant_state")["step"].tolist() == list(range(1500))


def test_writer_refuses_bad_options(tmp_path):
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "x").write_text("")
    with pytest.raises(BagError, match="already exists"):
        BagWriter(tmp_path / "used")
    with pytest.raises(BagError, match="compression 'gzip' is not one of lz4, zstd, none"):
        BagWriter(tmp_path / "b1", compression="gzip")
    with pytest.raises(BagError, match="max_file_size"):
        BagWriter(tmp_path / "b2", max_file_size=10)


def test_metadata_of_older_rosbag2_versions_is_read():
    """A version-8 document (Iron): offered_qos_profiles as a YAML string with numeric policies."""
    from tirebench_bag import BagInfo

    profiles = (
        "- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: "
        "9223372036\n"
        "    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: "
        "1\n"
        "  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n"
        "  avoid_ros_namespace_conventions: false"
    )
    document = {
        "version": 8,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": 5},
        "starting_time": {"nanoseconds_since_epoch": 7},
        "message_count": 3,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": "/chatter",
                    "type": "std_msgs/msg/String",
                    "serialization_format": "cdr",
                    "offered_qos_profiles": profiles,
                    "type_description_hash": "RIHS01_" + "0" * 64,
                },
                "message_count": 3,
            }
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": ["b_0.mcap"],
        "files": [
            {
                "path": "b_0.mcap",
                "starting_time": {"nanoseconds_since_epoch": 7},
                "duration": {"nanoseconds": 5},
                "message_count": 3,
            }
        ],
        "custom_data": None,
        "ros_distro": "iron",
    }
    info = BagInfo.from_yaml(document)
    (profile,) = info.topics[0].offered_qos_profiles
    assert (
        profile["history"],
        profile["reliability"],
        profile["durability"],
        profile["liveliness"],
    ) == ("keep_last", "reliable", "volatile", "automatic")
    assert profile["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    assert info.custom_data == {} and info.files[0].message_count == 3 and info.version == 8
    # Written back, it is a version-9 document with the sequence form rosbag2 Jazzy reads.
    again = BagInfo.from_yaml(yaml.safe_load(info.serialized()))
    assert (
        again.version == 9
        and again.topics[0].offered_qos_profiles == info.topics[0].offered_qos_profiles
    )
