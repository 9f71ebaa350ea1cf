"""Topic and service names and QoS of the tirebench graph (one place for all nodes).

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

NAMESPACE = "tirebench"

PLANT_STATE = "plant_state"
REFERENCE = "reference"
MOTOR_COMMAND = "motor_command"
CONTROLLER_STATE = "controller_state"
PARAMETER_CHANGES = "parameter_changes"
RUN_VERDICT = (
    "run_verdict"  # the launcher's verdict of the run (tirebench_bringup.verdict), for the recorder
)
CLOCK = "/clock"
DIAGNOSTICS = "/diagnostics"

RESET_SERVICE = "reset"
EMERGENCY_STOP_SERVICE = "emergency_stop"
START_SERVICE = "start"
CONTROLLER_RESET_SERVICE = "controller/reset"
#: tirebench_msgs/ResetController: the reset with the run's start (steady | cold), MODEL.md §5.1.
CONTROLLER_RESET_RUN_SERVICE = "controller/reset_run"

# Type names as they appear in the graph.
TOPIC_TYPES = {
    PLANT_STATE: "tirebench_msgs/msg/PlantState",
    REFERENCE: "tirebench_msgs/msg/Reference",
    MOTOR_COMMAND: "tirebench_msgs/msg/MotorCommand",
    CONTROLLER_STATE: "tirebench_msgs/msg/ControllerState",
    # Accepted runtime parameter changes of every node, stamped with the bench time t_k of
    # the step k from which each applies (tirebench_plant.node_parameters.ChangeAnnouncer).
    PARAMETER_CHANGES: "rcl_interfaces/msg/ParameterEvent",
}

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
