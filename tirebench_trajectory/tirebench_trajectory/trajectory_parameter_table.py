"""The trajectory node's parameter table: maneuver, set, lookahead, the controller's map (no ROS).

Every parameter is read-only: nothing can change mid-maneuver.  The
trajectory node declares each from here (:mod:`tirebench_trajectory.trajectory_node`)
and ``tirebench launch`` validates a launch's trajectory values with the same
records before anything starts; ``friction_map.*`` (the controller's map μ̂
the inversion uses, default the bench's) is checked as one friction block
(:func:`tirebench_model.parameters.friction_parameters_from_mapping`).
"""

from __future__ import annotations

from tirebench_node.runtime_parameters import CONTROL_PERIOD, MODE
from tirebench_params.node_parameter import NodeParameter, ParameterTable
from tirebench_params.ranges import Range
from tirebench_plant.bench_parameter_table import bench_node_table

#: Samples published ahead of the bench clock, by mode, when ``lookahead_steps`` is 0.
DEFAULT_LOOKAHEAD = {"lockstep": 20, "realtime": 50}
#: The key family of the controller's friction map μ̂ the trajectory inverts with.
FRICTION_MAP = "friction_map."

LOOKAHEAD_STEPS = NodeParameter(
    "lookahead_steps",
    0,
    f"samples published ahead of the bench clock; 0 = the mode's default ({DEFAULT_LOOKAHEAD})",
    Range("n_ahead", "", low=0, high=100000, integer=True),
)
MANEUVER = NodeParameter("maneuver", "ramp", "maneuver preset of the maneuver set")
MANEUVER_SET = NodeParameter(
    "maneuver_set", "", "maneuver set name or YAML file; '' = the parameter set's own"
)


def trajectory_table() -> ParameterTable:
    """Every parameter the trajectory node declares: mode, period, these, the map's family, the
    bench's, the runtime's."""
    return bench_node_table(
        "trajectory",
        (MODE, CONTROL_PERIOD, LOOKAHEAD_STEPS, MANEUVER, MANEUVER_SET),
        (FRICTION_MAP,),
    )


#: The trajectory's own parameter names (the bench set's keys and the map's aside).
OWN_PARAMETERS = trajectory_table().names()
