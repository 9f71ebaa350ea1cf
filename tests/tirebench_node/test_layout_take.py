"""The plant's read of a raw MotorCommand (tirebench_node.layout_take.CommandReader), against
rclpy's full deserialisation of the same bytes (issue 29: the take any process can flood)."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.ros


def test_the_fixed_cost_read_agrees_with_the_full_deserialisation():
    from rclpy.serialization import deserialize_message, serialize_message

    from tirebench_msgs.msg import MotorCommand
    from tirebench_node.layout_take import CommandReader, TakenCommand

    reader = CommandReader()
    assert reader.fast  # the message is laid out as the reader expects
    for length in range(0, 40):  # every alignment of the fields after the header's frame_id
        message = MotorCommand(
            step=2**64 - 1 - length,
            run_id=0x0123_4567_89AB_CDEF ^ length,
            voltage=-1.5 * length - 1e-300,
            sample_token=2**32 - 1 - length,
            mac=2**63 + length,
        )
        message.header.frame_id = "f" * length
        message.header.stamp.sec = length
        data = serialize_message(message)
        taken, full = reader.read(data), deserialize_message(data, MotorCommand)
        assert isinstance(taken, TakenCommand), length
        for name in TakenCommand.FIELDS:
            assert getattr(taken, name) == getattr(full, name), (length, name)


def test_bytes_that_are_no_command_read_as_none_never_raise():
    from tirebench_node.layout_take import CommandReader

    reader = CommandReader()
    for data in (
        b"",
        b"\x00\x01\x00\x00",
        b"\x00\x01\x00\x00" + b"\xff" * 20,  # a frame_id longer than the message
        bytes(range(64)),  # CDR, but its frame_id length says 0x0f0e0d0c characters
        b"\x00\x01\x00\x00" + bytes(8) + b"\xff\xff\xff\x7f" + bytes(50),
    ):
        assert reader.read(data) is None, data
