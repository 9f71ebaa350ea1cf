"""The simulated plant's own ROS parameters declared on its node, and their runtime changes.

What each parameter is — default, meaning, range, what may change — is the
plant's table (:mod:`tirebench_plant.plant_parameter_table`, ROS-free: the
launcher checks a launch with it); this module declares it on the node (the
bench set's keys: :mod:`tirebench_plant.bench_parameters`).  At run time
``command_timeout`` and the three trips may change (``ros2 param set``): the
change is checked as at start and applies from the next step; during a run
each may be tightened, never loosened (:func:`change_problem`).  A trip above
its rating is warned about and held at the rating at start
(:func:`declare_limit`) and refused at run time (the range).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from rclpy.node import Node
from rclpy.parameter import Parameter

from tirebench_model.parameters import BenchParameters
from tirebench_model.safety import SafetyLimits
from tirebench_node.node_parameters import NodeParameter, declare_parameter, overrides
from tirebench_node.parameter_spec import ParameterDefault
from tirebench_plant.bench_parameters import hold_at_rating
from tirebench_plant.plant_parameter_table import (
    LIMIT_FIELDS,
    OWN_PARAMETERS,
    SAFETY_LIMITS,
    PlantParameters,
    plant_parameters,
    running_change_problem,
)

__all__ = [
    "LIMIT_FIELDS",
    "OWN_PARAMETERS",
    "SAFETY_LIMITS",
    "PlantParameters",
    "change_problem",
    "declare_limit",
    "declare_limits",
    "limits_with_changes",
    "plant_parameters",
]


def declare_limit(
    node: Node, spec: NodeParameter[float], rating_key: str, params: BenchParameters
) -> float:
    """A safety limit: declared as given, but never above its rating (warned about, held at it)."""
    if spec.name == "over_current_limit" and overrides(node).get(spec.name) == 0:
        node._parameter_overrides.pop(spec.name)  # the documented "0 = 1.2 × current_limit"
    hold_at_rating(node, spec.name, spec.default, rating_key, params)
    return float(declare_parameter(node, spec))


def declare_limits(node: Node, specs: PlantParameters, params: BenchParameters) -> dict[str, float]:
    """The three trips of :data:`SAFETY_LIMITS`, each declared by :func:`declare_limit`."""
    by_name = {
        "over_current_limit": specs.over_current_limit,
        "tire_speed_limit": specs.tire_speed_limit,
        "roller_speed_limit": specs.roller_speed_limit,
    }
    return {
        name: declare_limit(node, by_name[name], rating, params)
        for name, rating in SAFETY_LIMITS.items()
    }


def change_problem(
    spec: NodeParameter[ParameterDefault] | None,
    parameter: Parameter,
    running: bool,
    limits: SafetyLimits,
) -> str | None:
    """The start-up check of a runtime change, plus: no safety limit (a trip, the command
    timeout) loosened during a run.

    Args:
        spec: the parameter changed (None: not one of the plant's own).
        parameter: the change.
        running: a run goes on.
        limits: the limits in force.
    """
    if spec is None or spec.read_only:
        return f"'{parameter.name}' is read-only: restart the plant to change it"
    problem = spec.problem(parameter.value)
    if problem is not None:
        return problem
    if parameter.name in LIMIT_FIELDS and running:
        current = float(getattr(limits, LIMIT_FIELDS[parameter.name]))
        return running_change_problem(parameter.name, float(parameter.value), current)
    return None


def limits_with_changes(limits: SafetyLimits, changes: Sequence[Parameter]) -> SafetyLimits:
    """``limits`` with the accepted ``changes`` of :data:`LIMIT_FIELDS` applied."""
    values = {LIMIT_FIELDS[p.name]: float(p.value) for p in changes if p.name in LIMIT_FIELDS}
    return dataclasses.replace(limits, **values)
