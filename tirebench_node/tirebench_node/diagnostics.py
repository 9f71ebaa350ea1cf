"""A node's ``/diagnostics``: one status per concern, one array per publication.

Every tirebench node reports on ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``,
the topic ROS tools read) at 1 Hz: a status named ``"tirebench: <part>"`` with
a level, a one-line message and its counters as key/value strings.  The run
verdict and the recorder read those values back by key.
"""

from __future__ import annotations

from collections.abc import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from tirebench_node import topics

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR


def diagnostic_status(
    *,
    level: bytes,
    name: str,
    message: str,
    hardware_id: str,
    values: Mapping[str, object],
) -> DiagnosticStatus:
    """A status whose ``values`` are written as ``str(value)`` in their order."""
    return DiagnosticStatus(
        level=level,
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=key, value=str(value)) for key, value in values.items()],
    )


class DiagnosticsPublisher:
    """Publishes a node's statuses on ``/diagnostics``, stamped with the node's clock."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.publisher = node.create_publisher(
            DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS
        )

    def publish(self, *statuses: DiagnosticStatus) -> None:
        array = DiagnosticArray(status=list(statuses))
        array.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(array)
