"""The fields of the ROS messages the launcher reads, as Protocols.

rosidl's generated message and service classes carry no type information
(mypy sees them as untyped modules); these Protocols say which fields the
launcher, its run monitor and its run guard read, with their Python types.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol


class KeyValueMessage(Protocol):
    """``diagnostic_msgs/KeyValue``."""

    key: str
    value: str


class DiagnosticStatusMessage(Protocol):
    """``diagnostic_msgs/DiagnosticStatus``: ``level`` is a ``byte`` (bytes, or an int when a
    Python publisher set it so)."""

    level: bytes | int
    name: str
    message: str
    values: Sequence[KeyValueMessage]


class DiagnosticArrayMessage(Protocol):
    """``diagnostic_msgs/DiagnosticArray``."""

    status: Sequence[DiagnosticStatusMessage]


class LifelineMessage(Protocol):
    """``std_msgs/UInt64`` on the lifeline topic: a launcher's run id."""

    data: int


class ServiceAnswer(Protocol):
    """The response of every tirebench service (ResetBench, ResetController, StartManeuver)."""

    success: bool
    message: str


class StartManeuverAnswer(ServiceAnswer, Protocol):
    """``tirebench_msgs/StartManeuver`` response: the run's last step and its duration [s]."""

    last_step: int
    duration: float
