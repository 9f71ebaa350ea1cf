"""Fill any ROS message with distinct, non-default values (for round-trip tests)."""

from __future__ import annotations

import random

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

# Reliable and transient-local: a message published before the echo's
# subscription matched is still delivered.
QOS = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


def filled_message(message_type, seed: int):
    """An instance of ``message_type`` whose every field differs from its default."""
    rng = random.Random(seed)
    message = message_type()
    for name, type_name in message.get_fields_and_field_types().items():
        setattr(message, name, _value(getattr(message, name), type_name, rng))
    return message


def _value(current, type_name: str, rng: random.Random):
    if type_name == "boolean":
        return not current
    if type_name in ("double", "float"):
        return rng.uniform(-1e3, 1e3) + 0.123456789
    if type_name.startswith(("uint", "octet", "byte")):
        bits = int(type_name[4:]) if type_name[4:].isdigit() else 8
        return rng.randrange(1, 2 ** min(bits, 63))
    if type_name.startswith("int"):
        bits = int(type_name[3:])
        return rng.randrange(-(2 ** (bits - 1)) + 1, 2 ** (bits - 1))
    if type_name == "string":
        return f"value-{rng.randrange(10**6)}"
    if hasattr(current, "get_fields_and_field_types"):  # nested message
        nested = type(current)()
        for name, nested_type in nested.get_fields_and_field_types().items():
            setattr(nested, name, _value(getattr(nested, name), nested_type, rng))
        return nested
    raise TypeError(f"no test value for field type {type_name!r}")
