"""QoS profiles as rosbag2 (Jazzy, metadata version 9) stores them.

rosbag2 keeps each topic's *offered* QoS profiles (one per publisher it saw)
twice: in ``metadata.yaml`` under ``topic_metadata.offered_qos_profiles`` as a
YAML sequence, and in the MCAP channel's metadata under the key
``offered_qos_profiles`` as the same sequence dumped to a YAML string.  Since
version 9 the policies are written by name (``rmw_qos_*_policy_to_str``:
``keep_all``, ``reliable``, ``volatile``, ``automatic``, ...) instead of by
number; durations are ``{sec, nsec}`` with "infinite" as
``{sec: 9223372036, nsec: 854775807}`` (rosbag2_storage ``qos.cpp``).

The functions accept anything with rclpy ``QoSProfile`` attributes, so this
module does not import rclpy.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import SupportsIndex, SupportsInt, TypedDict

import yaml

# rmw enum value -> the name rmw_qos_*_policy_to_str gives (rmw/types.h order).
HISTORY_NAMES = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
RELIABILITY_NAMES = {
    0: "system_default",
    1: "reliable",
    2: "best_effort",
    3: "unknown",
    4: "best_available",
}
DURABILITY_NAMES = {
    0: "system_default",
    1: "transient_local",
    2: "volatile",
    3: "unknown",
    4: "best_available",
}
LIVELINESS_NAMES = {
    0: "system_default",
    1: "automatic",
    3: "manual_by_topic",
    4: "unknown",
    5: "best_available",
}
INFINITE_NANOSECONDS = 9_223_372_036_854_775_807
INFINITE = {"sec": 9_223_372_036, "nsec": 854_775_807}
POLICY_KEYS = (
    "history",
    "depth",
    "reliability",
    "durability",
    "deadline",
    "lifespan",
    "liveliness",
    "liveliness_lease_duration",
    "avoid_ros_namespace_conventions",
)


class Duration(TypedDict):
    """A QoS duration as rosbag2 stores it: whole seconds and the nanoseconds beyond them."""

    sec: int
    nsec: int


class QosProfileRecord(TypedDict):
    """One offered profile as rosbag2 v9 writes it (policy names, not rmw numbers)."""

    history: str
    depth: int
    reliability: str
    durability: str
    deadline: Duration
    lifespan: Duration
    liveliness: str
    liveliness_lease_duration: Duration
    avoid_ros_namespace_conventions: bool


def _duration(value: object) -> Duration:
    if isinstance(value, Mapping):
        return {"sec": int(value["sec"]), "nsec": int(value["nsec"])}
    # rclpy Duration: 0 is "unspecified", RMW_DURATION_INFINITE is what a
    # discovered endpoint reports for "no limit"; both are stored as they are.
    nanoseconds = min(max(_integer(getattr(value, "nanoseconds", value)), 0), INFINITE_NANOSECONDS)
    return {"sec": nanoseconds // 1_000_000_000, "nsec": nanoseconds % 1_000_000_000}


def _integer(value: object) -> int:
    """``int(value)`` for what YAML or rclpy give (a number or a numeric string)."""
    if isinstance(value, SupportsInt | SupportsIndex | str | bytes):
        return int(value)
    raise TypeError(f"expected a number, got {type(value).__name__} {value!r}")


def _policy_name(value: object, names: Mapping[int, str]) -> str:
    if isinstance(value, str):
        if value not in names.values():
            raise ValueError(
                f"QoS policy value {value!r} is not one of {sorted(set(names.values()))}"
            )
        return value
    return names.get(_integer(value), "unknown")


def qos_to_dict(profile: object) -> QosProfileRecord:
    """One offered profile (an rclpy ``QoSProfile`` or a mapping) as rosbag2 v9 writes it."""
    get: Callable[[str], object] = (
        profile.get if isinstance(profile, Mapping) else lambda key: getattr(profile, key)
    )
    return {
        "history": _policy_name(get("history"), HISTORY_NAMES),
        "depth": _integer(get("depth")),
        "reliability": _policy_name(get("reliability"), RELIABILITY_NAMES),
        "durability": _policy_name(get("durability"), DURABILITY_NAMES),
        "deadline": _duration(get("deadline")),
        "lifespan": _duration(get("lifespan")),
        "liveliness": _policy_name(get("liveliness"), LIVELINESS_NAMES),
        "liveliness_lease_duration": _duration(get("liveliness_lease_duration")),
        "avoid_ros_namespace_conventions": bool(get("avoid_ros_namespace_conventions")),
    }


def dump_qos_profiles(profiles: Iterable[QosProfileRecord]) -> str:
    """The channel-metadata string: the profiles' YAML sequence (empty string for none)."""
    items = [dict(p) for p in profiles]
    if not items:
        return ""
    return yaml.safe_dump(items, sort_keys=False, default_flow_style=False)


def parse_qos_profiles(value: str | list[object] | None) -> list[QosProfileRecord]:
    """Profiles from a metadata.yaml sequence or a channel-metadata string (v8 numbers or v9
    names)."""
    if not value:
        return []
    items = yaml.safe_load(value) if isinstance(value, str) else value
    if not isinstance(items, list):
        raise ValueError(
            f"offered_qos_profiles must be a YAML sequence, got {type(items).__name__}"
        )
    return [qos_to_dict(item) for item in items]


def qos_profile_kwargs(profile: QosProfileRecord) -> dict[str, int]:
    """Keyword arguments for rclpy's ``QoSProfile`` from a stored profile (used by replay).

    Durations are left at their defaults: deadline, lifespan and liveliness do
    not affect whether a recorded stream can be delivered (rosbag2 drops them
    on playback too).
    """
    names = {v: k for k, v in HISTORY_NAMES.items()}
    reliability = {v: k for k, v in RELIABILITY_NAMES.items()}
    durability = {v: k for k, v in DURABILITY_NAMES.items()}
    return {
        "history": names[profile["history"]],
        "depth": max(int(profile["depth"]), 1),
        "reliability": reliability[profile["reliability"]],
        "durability": durability[profile["durability"]],
    }
