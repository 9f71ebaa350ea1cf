"""Topic and service names and QoS of the tirebench graph (one place for all nodes).

The names themselves live in :mod:`tirebench_node.topic_names` (ROS-free); this
module adds the QoS every node uses with them.

Names are relative, so they follow the node namespace (default ``/tirebench``;
remap with ``--ros-args -r __ns:=/other``).  ``/clock`` and ``/diagnostics``
are absolute, as ROS tools expect them.

QoS: every tirebench topic is RELIABLE with KEEP_ALL history.  In lockstep the
exchange is paced by its own round trip, so the only way to lose a message is
a slow subscriber (the recorder); with KEEP_ALL a reliable writer blocks
instead of overwriting unacknowledged samples: publishers wait rather than
drop.  Durability is VOLATILE: a late joiner does not get old samples.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from tirebench_node.topic_names import (
    CLOCK,
    CONTROLLER_RESET_RUN_SERVICE,
    CONTROLLER_RESET_SERVICE,
    CONTROLLER_STATE,
    DIAGNOSTICS,
    EMERGENCY_STOP_SERVICE,
    MOTOR_COMMAND,
    NAMESPACE,
    PARAMETER_CHANGES,
    PLANT_STATE,
    REFERENCE,
    RESET_SERVICE,
    RUN_VERDICT,
    START_SERVICE,
    TOPIC_TYPES,
)

__all__ = [
    "BENCH_QOS",
    "CLOCK",
    "CLOCK_QOS",
    "CONTROLLER_RESET_RUN_SERVICE",
    "CONTROLLER_RESET_SERVICE",
    "CONTROLLER_STATE",
    "DIAGNOSTICS",
    "DIAGNOSTICS_QOS",
    "EMERGENCY_STOP_SERVICE",
    "MOTOR_COMMAND",
    "NAMESPACE",
    "PARAMETER_CHANGES",
    "PLANT_STATE",
    "REFERENCE",
    "RESET_SERVICE",
    "RUN_VERDICT",
    "START_SERVICE",
    "TOPIC_TYPES",
    "VERDICT_QOS",
]

BENCH_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
# /clock is part of the record too (the trajectory follows it): the same rule.  A
# ROS time source subscribing best effort (rclpy's TimeSource) is compatible.
CLOCK_QOS = BENCH_QOS
DIAGNOSTICS_QOS = QoSProfile(depth=10)
# The run verdict: one message per run, latched so that a recorder joining late still gets it.
VERDICT_QOS = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
