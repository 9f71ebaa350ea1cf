"""Bulk CDR decoding against rclpy's own deserializer, field by field."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from tirebench_bag.cdr import FieldReader, UnsupportedLayout, decode_messages, probe_layout
from tirebench_bag.decoding import _decode_generic
from tirebench_bag.message_definitions import full_definition_text, parse_schema
from tirebench_bag.run_metadata import TopicCounts, step_reader


def _fields(message_class) -> dict[str, str]:
    return message_class.get_fields_and_field_types()


def _random_message(message_class, rng: np.random.Generator, frame_id: str):
    message = message_class()
    for name, kind in _fields(message_class).items():
        if kind == "double":
            setattr(message, name, float(rng.normal(scale=1e3)))
        elif kind == "boolean":
            setattr(message, name, bool(rng.integers(2)))
        elif kind == "uint64":
            setattr(message, name, int(rng.integers(0, 2**63)))
        elif kind == "uint8":
            setattr(message, name, int(rng.integers(0, 256)))
    message.header.stamp.sec = int(rng.integers(-(2**31), 2**31))
    message.header.stamp.nanosec = int(rng.integers(0, 10**9))
    message.header.frame_id = frame_id
    return message


@pytest.mark.parametrize(
    "type_name", ["PlantState", "Reference", "MotorCommand", "ControllerState"]
)
def test_tirebench_types_decode_like_rclpy(type_name):
    import tirebench_msgs.msg as msgs

    message_class = getattr(msgs, type_name)
    rng = np.random.default_rng(7)
    # Mixed frame ids: different lengths, and equal lengths with different
    # string lengths (padding), so several layouts share a byte length.
    frame_ids = ["", "a", "map", "base_link", "ab", "", "odom", "a" * 7]
    messages = [
        _random_message(message_class, rng, frame_ids[i % len(frame_ids)]) for i in range(64)
    ]
    data = [serialize_message(m) for m in messages]
    full_name = f"tirebench_msgs/msg/{type_name}"
    columns = decode_messages(
        parse_schema(full_name, full_definition_text(full_name)), full_name, data
    )
    for index, raw in enumerate(data):
        expected = deserialize_message(raw, message_class)
        assert columns["header.stamp.sec"][index] == expected.header.stamp.sec
        assert columns["header.stamp.nanosec"][index] == expected.header.stamp.nanosec
        assert columns["header.frame_id"][index] == expected.header.frame_id
        for name in _fields(message_class):
            if name != "header":
                assert columns[name][index] == getattr(expected, name), f"{name} of message {index}"
    assert (
        columns["step"].dtype == np.uint64
        and columns["tire_speed" if type_name == "PlantState" else "step"].size == 64
    )


def test_nested_sequences_decode_and_match_the_per_message_fallback():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    arrays = []
    for k in range(6):
        array = DiagnosticArray()
        array.header.stamp.sec = k
        array.status = [
            DiagnosticStatus(
                level=bytes([k % 3]),
                name=f"status {k}",
                message="ok" * k,
                values=[KeyValue(key="step", value=str(k))] * (k % 2 + 1),
            )
        ]
        arrays.append(serialize_message(array))
    name = "diagnostic_msgs/msg/DiagnosticArray"
    text = full_definition_text(name)
    by_layout = decode_messages(parse_schema(name, text), name, arrays)
    assert by_layout["header.stamp.sec"].tolist() == list(range(6))
    assert by_layout["status[0].name"].tolist() == [f"status {k}" for k in range(6)]
    assert by_layout["status[0].level"].tolist() == [k % 3 for k in range(6)]
    assert by_layout["status[0].values[1].value"].tolist() == ["", "1", "", "3", "", "5"]
    generic = _decode_generic(name, text, [memoryview(a) for a in arrays])
    for field in (
        "header.stamp.sec",
        "status[0].name",
        "status[0].message",
        "status[0].values[0].key",
    ):
        assert generic[field].tolist() == by_layout[field].tolist(), field


def test_sequences_of_primitives_decode_with_their_lengths():
    from std_msgs.msg import Float64MultiArray

    data = [
        serialize_message(Float64MultiArray(data=[float(i) * j for i in range(j)]))
        for j in (3, 3, 5, 0)
    ]
    name = "std_msgs/msg/Float64MultiArray"
    columns = decode_messages(parse_schema(name, full_definition_text(name)), name, data)
    assert columns["data[0]"][:3].tolist() == [0.0, 0.0, 0.0]
    assert columns["data[2]"][:3].tolist() == [6.0, 6.0, 10.0]
    assert np.isnan(columns["data[4]"][0]) and columns["data[4]"][2] == 20.0  # absent where shorter


def test_field_reader_and_step_counts():
    from tirebench_msgs.msg import PlantState

    name = "tirebench_msgs/msg/PlantState"
    text = full_definition_text(name)
    read_step = step_reader(name, text)
    assert read_step is not None
    assert (
        step_reader("rosgraph_msgs/msg/Clock", full_definition_text("rosgraph_msgs/msg/Clock"))
        is None
    )
    reader = FieldReader(parse_schema(name, text), name, ("step", "current"))
    counts = TopicCounts()
    for step, frame_id in [(0, ""), (1, "x"), (2, "xyz"), (5, ""), (4, "ab"), (6, "")]:
        message = PlantState(step=step, current=step * 0.5)
        message.header.frame_id = frame_id
        raw = serialize_message(message)
        assert reader.read(raw) == (step, step * 0.5)
        counts.add(read_step(raw))
    assert (
        counts.received,
        counts.missed,
        counts.out_of_order,
        counts.first_step,
        counts.last_step,
    ) == (6, 2, 1, 0, 6)  # 3 and 4 missing when 5 came; the late 4 is out of order, not un-missed


def test_probe_refuses_truncated_and_foreign_encapsulations():
    from tirebench_msgs.msg import MotorCommand

    name = "tirebench_msgs/msg/MotorCommand"
    definitions = parse_schema(name, full_definition_text(name))
    raw = serialize_message(MotorCommand(step=3, voltage=1.0))
    assert probe_layout(definitions, name, raw).length == len(raw)
    with pytest.raises(UnsupportedLayout, match="ends"):
        probe_layout(definitions, name, raw[:20])
    with pytest.raises(UnsupportedLayout, match="encapsulation"):
        probe_layout(definitions, name, b"\x00\x0a" + raw[2:])


def test_counts_survive_a_bogus_step_and_still_find_real_gaps():
    counts = TopicCounts()
    for step in [0, 1, 2, 2**64 - 1, 3, 4, 7, 8, 8, 5, 9]:
        counts.add(step)
    # 2**64-1 was bogus (the stream went on from 2): out of range, its gap taken back;
    # 5 and 6 missing when 7 came, the late 5 out of order, the second 8 repeated.
    assert (
        counts.received,
        counts.missed,
        counts.out_of_order,
        counts.out_of_range,
        counts.repeated,
        counts.first_step,
        counts.last_step,
    ) == (11, 2, 1, 1, 1, 0, 9)
    # A bogus step followed by a real gap: the gap after the bogus step still counts.
    counts = TopicCounts()
    for step in [0, 1, 2**64 - 1, 5, 6]:
        counts.add(step)
    assert (counts.missed, counts.out_of_order, counts.out_of_range, counts.last_step) == (
        3,
        0,
        1,
        6,
    )
    # A regressing bogus step is out of order, nothing else.
    counts = TopicCounts()
    for step in [10, 11, 0, 12]:
        counts.add(step)
    assert (counts.missed, counts.out_of_order, counts.last_step) == (0, 1, 12)
