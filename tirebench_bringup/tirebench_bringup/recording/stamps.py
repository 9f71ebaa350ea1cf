"""A message's own time, read from its CDR bytes: the recorder's ``publish_time``.

A type whose first field is a ``std_msgs/Header`` (its ``stamp``) or a
``builtin_interfaces/Time`` (``rosgraph_msgs/Clock``'s ``clock``) says what time
each message stands for — bench time for the tirebench topics.  The recorder
writes it as the message's ``publish_time``; the live view decimates by it.
It is read by layout (the 4-byte encapsulation header, then ``int32 sec``,
``uint32 nanosec``), not by deserializing the message.
"""

from __future__ import annotations

import struct
from collections.abc import Callable

from tirebench_bag import normalize_type_name, parse_schema

#: First-field types that carry a time: a header's stamp, or a Time itself.
STAMP_TYPES = ("std_msgs/msg/Header", "builtin_interfaces/msg/Time")


def stamp_reader(type_name: str, definition: str) -> Callable[[bytes], int] | None:
    """ns of the header stamp (or Clock time) of a serialized message, when the type starts with
    one."""
    try:
        root = parse_schema(type_name, definition)[normalize_type_name(type_name)]
    except ValueError:
        return None
    if not root.fields or root.fields[0].array is not None:
        return None
    first = root.fields[0].type_name
    if first not in STAMP_TYPES:
        return None
    little, big = struct.Struct("<iI"), struct.Struct(">iI")

    def read(data: bytes) -> int:
        sec: int
        nanosec: int
        sec, nanosec = (little if data[1] & 1 else big).unpack_from(data, 4)
        return sec * 1_000_000_000 + nanosec

    return read
