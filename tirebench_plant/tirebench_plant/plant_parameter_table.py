"""The simulated plant's parameter table: defaults, meaning, ranges, what may change (no ROS).

The plant node declares every one from here (:mod:`tirebench_plant.plant_parameters`
is the ROS side) and ``tirebench launch`` validates a launch's plant values with
the same records before anything starts.  At run time ``command_timeout`` and
the three trips may change; during a run only towards safety
(:data:`TIGHTEN_ONLY`: a shorter timeout, a lower trip), never above a
rating (``over_current_limit`` ≤ ``driver_current_rating``,
``tire_speed_limit`` ≤ ``tire_speed_rating``, ``roller_speed_limit`` ≤
``roller_speed_rating``, keys of the parameter set): at start a trip above
its rating is warned about and held at the rating (:func:`held_at_rating`),
at run time it is refused (the range).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from tirebench_model.parameters import BenchParameters
from tirebench_model.safety import (
    DEFAULT_ROLLER_SPEED_LIMIT,
    DEFAULT_TIRE_SPEED_LIMIT,
    default_over_current_limit,
)
from tirebench_node.runtime_parameters import CONTROL_PERIOD, MODE, RUNTIME_PARAMETERS
from tirebench_params.node_parameter import NodeParameter, ParameterDefault, ParameterTable
from tirebench_params.ranges import Range
from tirebench_plant.bench_parameter_table import PARAMETER_SET, bench_node_table

#: The longest command timeout a plant takes [s] (lockstep: wall clock on a loaded machine).
MAX_COMMAND_TIMEOUT = 60.0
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
#: What a run may only tighten (a smaller value is safer): the trips and the command timeout.
TIGHTEN_ONLY = tuple(LIMIT_FIELDS)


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

    def specs(self) -> tuple[NodeParameter[ParameterDefault], ...]:
        return (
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

    def by_name(self) -> dict[str, NodeParameter[ParameterDefault]]:
        return {spec.name: spec for spec in self.specs()}

    def table(self) -> ParameterTable:
        """Every parameter the plant node declares: mode, period, these, the bench's, the
        runtime's."""
        return bench_node_table("plant", (MODE, CONTROL_PERIOD, *self.specs()))


#: The plant's own parameter names, in its table's order (the bench set's keys aside).
OWN_PARAMETERS = (
    (MODE.name, CONTROL_PERIOD.name)
    + tuple(f.name for f in dataclasses.fields(PlantParameters))
    + (PARAMETER_SET.name,)
    + RUNTIME_PARAMETERS
)


def default_command_timeout(mode: str, period: float) -> float:
    """The plant's command timeout [s]: 0.5 s of wall clock in lockstep, 5 periods in real time."""
    return 0.5 if mode == "lockstep" else 5 * period


def plant_parameters(params: BenchParameters, mode: str, period: float) -> PlantParameters:
    """The plant's own parameters: defaults, meaning, allowed values (the one validator)."""
    return PlantParameters(
        command_timeout=NodeParameter(
            "command_timeout",
            default_command_timeout(mode, period),
            "a command older than this no longer counts: 0 V [s] (lockstep: wall clock)",
            Range("t_out", "s", low=0.0, high=MAX_COMMAND_TIMEOUT, low_open=True),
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


def held_at_rating(
    name: str, value: object, rating_key: str, params: BenchParameters
) -> tuple[object, str | None]:
    """A safety trip given above its rating: held at the rating, and the warning that says so.

    Returns:
        (the value the trip is declared with, the warning or None).
    """
    rating = float(getattr(params, rating_key))
    if (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and value == value  # NaN is the range's to refuse, not a rating's to hold
        and abs(value) != float("inf")
        and value > rating
    ):
        return rating, (
            f"'{name}' = {value!r} is above '{rating_key}' = {rating:g}: the trip is held at the "
            f"rating ({rating:g}); raise '{rating_key}' in the parameter set only from the data "
            "sheet"
        )
    return value, None


def running_change_problem(name: str, value: float, current: float) -> str | None:
    """During a run, a change of :data:`TIGHTEN_ONLY` that would loosen it is refused (the
    value in force is ``current``)."""
    if name in TIGHTEN_ONLY and value > current:
        return (
            f"'{name}' = {value!r} would loosen the limit ({current:g}) during a run: "
            "refused (tightening is allowed; loosen between runs)"
        )
    return None
