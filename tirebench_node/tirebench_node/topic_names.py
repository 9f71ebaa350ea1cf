"""Topic and service names and message types of the tirebench graph, without rclpy.

The ROS-free half of :mod:`tirebench_node.topics` (which adds the QoS): the
bag tools (analysis, export, the recorder's topic list) name the topics from
here and stay importable where rclpy is not.  Names are relative, so they
follow the node namespace (default ``/tirebench``); ``/clock`` and
``/diagnostics`` are absolute, as ROS tools expect them.
"""

from __future__ import annotations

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
#: tirebench_msgs/ResetController: the reset with the run's start (steady | cold), docs/model.md
#: §5.1.
CONTROLLER_RESET_RUN_SERVICE = "controller/reset_run"

# Type names as they appear in the graph.
TOPIC_TYPES = {
    PLANT_STATE: "tirebench_msgs/msg/PlantState",
    REFERENCE: "tirebench_msgs/msg/Reference",
    MOTOR_COMMAND: "tirebench_msgs/msg/MotorCommand",
    CONTROLLER_STATE: "tirebench_msgs/msg/ControllerState",
    # Accepted runtime parameter changes of every node, stamped with the bench time t_k of
    # the step k from which each applies (tirebench_node.node_parameters.ChangeAnnouncer).
    PARAMETER_CHANGES: "rcl_interfaces/msg/ParameterEvent",
}
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
DIAGNOSTICS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
#: The launcher's verdict: one status whose values are the verdict record.
RUN_VERDICT_TYPE = "diagnostic_msgs/msg/DiagnosticStatus"

#: What a run's bag records by default (the recorder's topic list, in its order).
RECORDED_TOPICS = (
    PLANT_STATE,
    REFERENCE,
    MOTOR_COMMAND,
    CONTROLLER_STATE,
    PARAMETER_CHANGES,
    CLOCK,
    DIAGNOSTICS,
    RUN_VERDICT,
)
