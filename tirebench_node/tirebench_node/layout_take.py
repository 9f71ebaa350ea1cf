"""The few fields a hot loop needs of a message it takes raw, read by the CDR layout (issue 18).

A lockstep step's critical path holds two takes: the controller's of ``PlantState`` and the
plant's of ``MotorCommand``.  rclpy deserialises a taken message in full, every field through
its checked Python setter: ≈ 43 µs for the 30-field ``PlantState`` and ≈ 14 µs for a
``MotorCommand`` on this machine.  A subscription created with ``raw=True`` hands over the CDR
bytes instead, and :class:`LayoutReader` reads only the named fields by their offsets
(``tirebench_bag.cdr.FieldReader``, as the launcher reads its states: ≈ 3 µs) into a small
record with the message's own attribute names, so the node handles it like the message.  A
sample whose layout the reader cannot follow is deserialised in full (same attributes).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message

from tirebench_bag.cdr import FieldReader
from tirebench_bag.message_definitions import full_definition_text, parse_schema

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
    """What the plant reads of a ``MotorCommand``: the sample it answers and its voltage."""

    FIELDS = ("step", "run_id", "sample_token", "voltage")
    __slots__ = ("step", "run_id", "sample_token", "voltage")

    def __init__(self, values: tuple[float | int, ...]) -> None:
        step, run_id, token, voltage = values
        self.step, self.run_id, self.sample_token = int(step), int(run_id), int(token)
        self.voltage = float(voltage)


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

    def read(self, data: bytes) -> RecordT | MessageT:
        """The record, or the whole message where the layout cannot be followed."""
        values = self._reader.read(data)
        if values is None:
            return deserialize_message(data, self.message_type)
        return self.record(values)
