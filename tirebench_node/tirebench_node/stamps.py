"""Bench time t [s] as a ROS ``builtin_interfaces/Time`` stamp (nearest nanosecond)."""

from __future__ import annotations

from builtin_interfaces.msg import Time


def stamp_from_seconds(seconds: float) -> Time:
    """The stamp of bench time ``seconds`` (t of docs/model.md, simulated time in lockstep)."""
    nanoseconds = round(seconds * 1e9)
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)
