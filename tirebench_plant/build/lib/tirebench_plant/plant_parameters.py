"""The simulated plant's own ROS parameters: defaults, meaning, allowed values, runtime changes.

Every one is declared with its effective value, unit and range
(:func:`plant_parameters`); the bench set's keys are declared read-only
(:mod:`tirebench_plant.bench_parameters`).  At run time ``command_timeout``
and the three trips may change (``ros2 param set``): the change is checked as
at start and applies from the next step.  A trip may be tightened during a
run, never loosened (:func:`change_problem`), and never set above its rating
(``over_current_limit`` ≤ ``driver_current_rating``, ``tire_speed_limit`` ≤
``tire_speed_rating``, ``roller_speed_limit`` ≤ ``roller_speed_rating``, keys
of the parameter set): at start a higher value is warned about and held at
the rating (:func:`declare_limit`), at run time it is refused (the range).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

from rclpy.node import Node
from rclpy.parameter import Parameter

from tirebench_model.parameters import BenchParameters
from tirebench_model.safety import (
    DEFAULT_ROLLER_SPEED_LIMIT,
    DEFAULT_TIRE_SPEED_LIMIT,
    SafetyLimits,
    default_over_current_limit,
)
from tirebench_node import node_runtime
from tirebench_node.node_parameters import NodeParameter, declare_parameter, overrides
from tirebench_node.parameter_spec import ParameterDefault
from tirebench_params.ranges import Range
from tirebench_plant.bench_parameters import hold_at_rating

OWN_PARAMETERS = (
    "mode",
    "control_period",
    "command_timeout",
    "over_current_limit",
    "tire_speed_limit",
    "roller_speed_limit",
    "stateless_friction",
    "autostart",
    "parameter_perturbation",
    "perturbation_seed",
    "identity_check",
) + node_runtime.RUNTIME_PARAMETERS
#: The safety limits a run may tighten (never loosen) and the rating each is bounded by.
SAFETY_LIMITS = {
    "over_current_limit": "driver_current_rating",
    "tire_speed_limit": "tire_speed_rating",
    "roller_speed_limit": "roller_speed_rating",
}
#: The parameters that may change at run time, and the SafetyLimits field each sets.
LIMIT_FIELDS = {
    "over_current_limit": "current_limit",
    "tire_speed_limit": "tire_speed_limit",
    "roller_speed_limit": "roller_speed_limit",
    "command_timeout": "command_timeout",
}


@dataclass(frozen=True)
class PlantParameters:
    """The plant's own parameters (module docstring), one :class:`NodeParameter` each."""

    command_timeout: NodeParameter[float]
    over_current_limit: NodeParameter[float]
    tire_speed_limit: NodeParameter[float]
    roller_speed_limit: NodeParameter[float]
    stateless_friction: NodeParameter[bool]
    autostart: NodeParameter[bool]
    parameter_perturbation: NodeParameter[float]
    perturbation_seed: NodeParameter[int]
    identity_check: NodeParameter[bool]

    def by_name(self) -> dict[str, NodeParameter[ParameterDefault]]:
        return {
            spec.name: spec
            for spec in (
                self.command_timeout,
                self.over_current_limit,
                self.tire_speed_limit,
                self.roller_speed_limit,
                self.stateless_friction,
                self.autostart,
                self.parameter_perturbation,
                self.perturbation_seed,
                self.identity_check,
            )
        }


def plant_parameters(params: BenchParameters, mode: str, period: float) -> PlantParameters:
    """The plant's own parameters: defaults, meaning, allowed values (the one validator)."""
    return PlantParameters(
        command_timeout=NodeParameter(
            "command_timeout",
            0.5 if mode == "lockstep" else 5 * period,
            "a command older than this no longer counts: 0 V [s] (lockstep: wall clock)",
            Range("t_out", "s", low=0.0, high=60.0, low_open=True),
            read_only=False,
        ),
        over_current_limit=NodeParameter(
            "over_current_limit",
            default_over_current_limit(params.current_limit),
            "over-current trip |i| [A] (default 1.2 × current_limit; 0 at start = that default)",
            Range("i_trip", "A", low=0.0, high=params.driver_current_rating, low_open=True),
            read_only=False,
        ),
        tire_speed_limit=NodeParameter(
            "tire_speed_limit",
            DEFAULT_TIRE_SPEED_LIMIT,
            "over-speed trip |ω1| [rad/s]",
            Range("ω1_trip", "rad/s", low=0.0, high=params.tire_speed_rating, low_open=True),
            read_only=False,
        ),
        roller_speed_limit=NodeParameter(
            "roller_speed_limit",
            DEFAULT_ROLLER_SPEED_LIMIT,
            "over-speed trip |ω2| [rad/s]",
            Range("ω2_trip", "rad/s", low=0.0, high=params.roller_speed_rating, low_open=True),
            read_only=False,
        ),
        stateless_friction=NodeParameter(
            "stateless_friction",
            False,
            "the plant uses the friction model's steady-state map (no friction state)",
        ),
        autostart=NodeParameter(
            "autostart", False, "start at rest (all zero) without waiting for a reset"
        ),
        parameter_perturbation=NodeParameter(
            "parameter_perturbation",
            0.0,
            "σ_p: the simulated bench's physical parameters are the set's times exp(σ_p·n), "
            "n standard normal per parameter (tirebench_model.parameter_perturbation); 0 = "
            "exactly the set [-]",
            Range("σ_p", "", low=0.0, high=0.5),
        ),
        perturbation_seed=NodeParameter(
            "perturbation_seed",
            0,
            "seed of the parameter perturbation",
            Range("seed", "", low=0.0, high=2.0**31 - 1, integer=True),
        ),
        identity_check=NodeParameter(
            "identity_check",
            True,
            "apply only this run's first answer to each sample "
            "(false: for the benchmark's A/B of its cost only)",
        ),
    )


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
    """The start-up check of a runtime change, plus: no safety limit loosened during a run.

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
    if parameter.name in SAFETY_LIMITS and running:
        current = float(getattr(limits, LIMIT_FIELDS[parameter.name]))
        if float(parameter.value) > current:
            return (
                f"'{parameter.name}' = {parameter.value!r} would loosen the limit "
                f"({current:g}) during a run: refused (tightening is allowed; loosen "
                "between runs)"
            )
    return None


def limits_with_changes(limits: SafetyLimits, changes: Sequence[Parameter]) -> SafetyLimits:
    """``limits`` with the accepted ``changes`` of :data:`LIMIT_FIELDS` applied."""
    values = {LIMIT_FIELDS[p.name]: float(p.value) for p in changes if p.name in LIMIT_FIELDS}
    return dataclasses.replace(limits, **values)
