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

One reader differs: the plant's own subscription to ``motor_command``
(:data:`COMMAND_INTAKE_QOS`), RELIABLE with KEEP_LAST 1000.  Any process on the graph can
publish on that topic (issue 29).  A KEEP_ALL reader whose history is full refuses what
comes (about 5 000 samples here) and holds up every writer — the controller's too — until
DDS repairs the refused samples: measured under a flood of 5 000 commands a second, a plant
that fell behind once never caught up (a step every 0.3 s, hundreds timed out).  KEEP_LAST
drops the oldest instead, and a command 1 000 messages behind the newest is stale anyway: the
plant times out to 0 V rather than stall, and no writer waits for it.  Reliability (lost
packets resent, across hosts) is the same.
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
    "COMMAND_INTAKE_QOS",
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
#: The plant's (and the driver's) reader of motor_command (module docstring).
COMMAND_INTAKE_QOS = QoSProfile(
    depth=1000,
    history=HistoryPolicy.KEEP_LAST,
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
