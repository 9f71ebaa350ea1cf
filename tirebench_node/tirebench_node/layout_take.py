"""The few fields a hot loop needs of a message it takes raw, read by the CDR layout (issue 18).

A lockstep step's critical path holds two takes: the controller's of ``PlantState`` and the
plant's of ``MotorCommand``.  rclpy deserialises a taken message in full, every field through
its checked Python setter: ≈ 43 µs for the 30-field ``PlantState`` and ≈ 14 µs for a
``MotorCommand`` on this machine.  A subscription created with ``raw=True`` hands over the CDR
bytes instead, and :class:`LayoutReader` reads only the named fields by their offsets
(``tirebench_bag.cdr.FieldReader``, as the launcher reads its states: ≈ 3 µs) into a small
record with the message's own attribute names, so the node handles it like the message.  A
sample whose layout the reader cannot follow is deserialised in full (same attributes); bytes
that are no such message at all (anyone may publish raw bytes on a topic) read as None, where a
full deserialisation would raise.

The plant's take of ``MotorCommand`` is also the one any process on the graph can flood
(issue 29), so :class:`CommandReader` reads it with one precompiled ``struct`` at an offset
computed from the header's ``frame_id`` length (≈ 1 µs, against ≈ 8 µs through the generic
reader, whose layout probe for an unseen message length costs ≈ 0.4 ms and whose cache grows
with every distinct length a sender makes up); any other encapsulation or length goes the
generic way.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Generic, TypeVar

from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message

from tirebench_bag.cdr import FieldReader
from tirebench_bag.message_definitions import full_definition_text, parse_schema
from tirebench_msgs.msg import MotorCommand

RecordT = TypeVar("RecordT")
#: The rosidl message class read (its full deserialisation is the fallback).
MessageT = TypeVar("MessageT")


class _Header:
    __slots__ = ("stamp",)

    def __init__(self, stamp: Time) -> None:
        self.stamp = stamp


class TakenState:
    """What the controller reads of a ``PlantState``: identity, stamp, ω1, ω2, i."""

    FIELDS = (
        "header.stamp.sec",
        "header.stamp.nanosec",
        "step",
        "run_id",
        "sample_token",
        "tire_speed",
        "roller_speed",
        "current",
    )
    __slots__ = (
        "header",
        "step",
        "run_id",
        "sample_token",
        "tire_speed",
        "roller_speed",
        "current",
    )

    def __init__(self, values: tuple[float | int, ...]) -> None:
        sec, nanosec, step, run_id, token, tire_speed, roller_speed, current = values
        self.header = _Header(Time(sec=int(sec), nanosec=int(nanosec)))
        self.step, self.run_id, self.sample_token = int(step), int(run_id), int(token)
        self.tire_speed = float(tire_speed)
        self.roller_speed = float(roller_speed)
        self.current = float(current)


class TakenCommand:
    """What the plant reads of a ``MotorCommand``: the sample it answers, its voltage and its
    authentication code."""

    FIELDS = ("step", "run_id", "sample_token", "voltage", "mac")
    __slots__ = ("step", "run_id", "sample_token", "voltage", "mac")

    def __init__(self, values: tuple[float | int, ...]) -> None:
        step, run_id, token, voltage, mac = values
        self.step, self.run_id, self.sample_token = int(step), int(run_id), int(token)
        self.voltage = float(voltage)
        self.mac = int(mac)


class LayoutReader(Generic[RecordT, MessageT]):
    """Raw CDR bytes of ``message_type`` → ``record`` of its ``fields`` (module docstring).

    Args:
        message_type: the rosidl message class (for the full deserialisation fallback).
        type_name: its name, e.g. ``tirebench_msgs/msg/PlantState``.
        record: builds the record from the fields' values, in ``record.FIELDS`` order.
    """

    def __init__(
        self,
        message_type: type[MessageT],
        type_name: str,
        record: Callable[[tuple[float | int, ...]], RecordT],
        fields: tuple[str, ...],
    ) -> None:
        self.message_type = message_type
        self.record = record
        self._reader = FieldReader(
            parse_schema(type_name, full_definition_text(type_name)), type_name, fields
        )

    def read(self, data: bytes) -> RecordT | MessageT | None:
        """The record, or the whole message where the layout cannot be followed (None: the
        bytes are not a message of this type)."""
        values = self._reader.read(data)
        if values is not None:
            return self.record(values)
        try:
            return deserialize_message(data, self.message_type)
        except RuntimeError:  # rclpy's RMWError: "Fast CDR exception deserializing message"
            return None


#: MotorCommand's fields in their order, as :class:`CommandReader` lays them out (checked
#: against the generated message: any change of it turns the fast path off).
_COMMAND_FIELDS = {
    "header": "std_msgs/Header",
    "step": "uint64",
    "run_id": "uint64",
    "voltage": "double",
    "sample_token": "uint32",
    "mac": "uint64",
}
_CDR_LITTLE_ENDIAN = 0x01  # encapsulation kind (XCDR1), what Fast DDS sends
_FRAME_ID_LENGTH = struct.Struct("<I")  # at byte 12: after the encapsulation and the stamp
# From ``step`` on: step, run_id, voltage, sample_token, 4 bytes of alignment, mac.
_COMMAND_TAIL = struct.Struct("<QQdI4xQ")


class CommandReader:
    """Raw CDR of a ``MotorCommand`` → :class:`TakenCommand` at a fixed cost (module docstring)."""

    def __init__(self) -> None:
        self.generic: LayoutReader[TakenCommand, MotorCommand] = LayoutReader(
            MotorCommand, "tirebench_msgs/msg/MotorCommand", TakenCommand, TakenCommand.FIELDS
        )
        self.fast = MotorCommand.get_fields_and_field_types() == _COMMAND_FIELDS

    def read(self, data: bytes) -> TakenCommand | MotorCommand | None:
        """The command's fields (the whole message where they cannot be read by layout; None:
        the bytes are no MotorCommand)."""
        if self.fast and len(data) >= 16 and data[1] == _CDR_LITTLE_ENDIAN and data[0] == 0:
            (characters,) = _FRAME_ID_LENGTH.unpack_from(data, 12)  # frame_id, with its NUL
            # CDR aligns relative to the payload after the 4-byte encapsulation header.
            start = 4 + ((12 + characters + 7) & ~7)
            if 0 <= len(data) - start - _COMMAND_TAIL.size < 4:  # the tail, and at most padding
                step, run_id, voltage, token, mac = _COMMAND_TAIL.unpack_from(data, start)
                return TakenCommand((step, run_id, token, voltage, mac))
        return self.generic.read(data)
