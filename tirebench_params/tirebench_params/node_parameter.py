"""What one ROS parameter of a tirebench node is, and the table of one node's parameters (no ROS).

A :class:`NodeParameter` is checked the same way wherever a value comes from
— ``tirebench launch`` before any process starts, the command line and
parameter files when a node starts, ``ros2 param set`` at run time — by
:meth:`NodeParameter.problem`.  A :class:`ParameterTable` is every parameter
one node declares: the node declares from it (``tirebench_node.node_parameters``)
and the launcher validates a launch's whole configuration with it
(``tirebench_bringup.launch_validation``), so both judge a value alike.
Families of keys a node checks as a group (``gains.*``, ``friction_map.*``)
and the bench set's keys are named by the table but checked by their owners.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

from tirebench_params.parameter_file import ROS_BUILTIN_PARAMETERS, Scalar
from tirebench_params.ranges import Range

#: What a node parameter's default may be: a scalar or a sequence of one scalar type.
ParameterDefault = Scalar | Sequence[Scalar]
#: The type of one parameter's value (its default's type).
ValueT = TypeVar("ValueT", bound=ParameterDefault, covariant=True)


@dataclass(frozen=True)
class NodeParameter(Generic[ValueT]):
    """One parameter of a node: default, meaning, allowed values, whether it may change.

    Attributes:
        name: the ROS parameter name.
        default: its value when nobody gives one (its type is the parameter's type).
        description: what it is, with its symbol and unit.
        allowed: a numeric range, a tuple of allowed strings, or None (any value of the type;
            a double is always finite).
        read_only: refused at run time (the node cannot apply a change while it runs).
    """

    name: str
    default: ValueT
    description: str
    allowed: Range | tuple[str, ...] | None = None
    read_only: bool = True

    def coerce(self, value: object) -> object:
        """An integer where a double is expected is that double (``-p period:=1`` is 1.0)."""
        if (
            isinstance(self.default, float)
            and isinstance(value, int)
            and not isinstance(value, bool)
        ):
            return float(value)
        return value

    def problem(self, value: object) -> str | None:
        """Why ``value`` is not allowed (None if it is): the one check, before start, at start
        and at run time."""
        value = self.coerce(value)
        kind = type(self.default)
        if (
            kind is float
            and not isinstance(value, float)
            or kind is not float
            and type(value) is not kind
        ):
            return (
                f"'{self.name}' must be {_type_name(kind)}, got {_type_name(type(value))} {value!r}"
            )
        if isinstance(self.allowed, Range):
            # A range goes with a numeric default, and the value has the default's type.
            assert isinstance(value, int | float)
            if not self.allowed.contains(float(value)):
                return (
                    f"'{self.name}' ({self.allowed.symbol}) = {value!r} is outside its allowed "
                    f"range: {self.allowed.describe()}"
                )
        elif isinstance(self.allowed, tuple) and value not in self.allowed:
            shown = ", ".join(repr(choice) if not choice else choice for choice in self.allowed)
            return f"'{self.name}' = {value!r} is not one of the allowed values: {shown}"
        elif isinstance(value, float) and not math.isfinite(value):
            return f"'{self.name}' = {value!r} must be a finite number"
        return None


def _type_name(kind: type) -> str:
    return {
        float: "a double",
        int: "an integer",
        bool: "a bool (true/false)",
        str: "a string",
        list: "a list",
    }.get(kind, kind.__name__)


@dataclass(frozen=True)
class ParameterTable:
    """Every parameter one node declares (module docstring).

    Attributes:
        node: the node's name (``plant``, ``controller``, ...), for messages.
        parameters: its own parameters, each checked by itself.
        families: prefixes of keys the node checks as a group (``gains.``), by their owner.
        bench_keys: the bench set's keys the node also takes (empty: it reads no bench set).
    """

    node: str
    parameters: tuple[NodeParameter[ParameterDefault], ...]
    families: tuple[str, ...] = ()
    bench_keys: tuple[str, ...] = ()

    def by_name(self) -> dict[str, NodeParameter[ParameterDefault]]:
        return {spec.name: spec for spec in self.parameters}

    def names(self) -> tuple[str, ...]:
        """The node's own parameter names, in the table's order."""
        return tuple(spec.name for spec in self.parameters)

    def spec(self, name: str) -> NodeParameter[ParameterDefault] | None:
        return self.by_name().get(name)

    def with_parameters(self, *more: Iterable[NodeParameter[ParameterDefault]]) -> ParameterTable:
        """This table with ``more`` parameters after its own (a name already there is kept)."""
        known = set(self.names())
        added = [spec for group in more for spec in group if spec.name not in known]
        return ParameterTable(
            self.node, self.parameters + tuple(added), self.families, self.bench_keys
        )

    def is_bench_key(self, name: str) -> bool:
        return name in self.bench_keys or (bool(self.bench_keys) and name.startswith("friction."))

    def knows(self, name: str) -> bool:
        """Whether ``name`` is a parameter of this node (own, of a family, the bench's, or
        rcl's own: ``use_sim_time``, ``qos_overrides.*``)."""
        return (
            name in self.by_name()
            or name.startswith(self.families)
            or self.is_bench_key(name)
            or name.split(".")[0] in ROS_BUILTIN_PARAMETERS
        )

    def own_problems(self, values: Mapping[str, object]) -> list[str]:
        """The problems of the values of the node's own parameters among ``values``."""
        specs = self.by_name()
        return [
            problem
            for name, value in values.items()
            if name in specs and (problem := specs[name].problem(value)) is not None
        ]

    def unknown(self, name: str) -> str:
        """The refusal of ``name``, no parameter of this node (:func:`unknown_parameter`)."""
        return unknown_parameter(self.node, name, self.names(), self.families, self.bench_keys)


def unknown_parameter(
    node: str,
    name: str,
    own: Sequence[str],
    families: Sequence[str] = (),
    bench_keys: Sequence[str] = (),
) -> str:
    """The refusal of ``name``, no parameter of ``node``: the closest of its parameters — its
    own first (``tyre_speed_limit`` → ``tire_speed_limit``, not the bench's
    ``tire_speed_rating``) — and every one allowed, its own included."""
    grouped = [f"{family}*" for family in families]
    close = difflib.get_close_matches(name, list(own), n=1) or difflib.get_close_matches(
        name, [*grouped, *bench_keys], n=1
    )
    hint = f"; did you mean '{close[0]}'?" if close else ""
    allowed = ", ".join([*own, *grouped])
    if bench_keys:
        allowed += ", and the bench set's keys (" + ", ".join(bench_keys) + ", friction.*)"
    return f"unknown parameter '{name}' of {node}{hint} (allowed: {allowed})"
