"""What one ROS parameter of a tirebench node is: its default, meaning, allowed values, descriptor.

A :class:`NodeParameter` is checked the same way wherever a value comes from
— the command line and parameter files at start-up, ``ros2 param set`` at run
time — by :meth:`NodeParameter.problem`, and shown to ROS tools through the
:func:`descriptor` it declares (the full rule in the description always; a
``floating_point_range`` / ``integer_range`` when one closed pair of bounds
says it all).  Declaring one on a node is :mod:`tirebench_node.node_parameters`'
business.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from tirebench_params.parameter_file import Scalar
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
        allowed: a numeric range, a tuple of allowed strings, or None (any value of the type).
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
        """Why ``value`` is not allowed (None if it is): the one check, at start and at run time."""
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
            return f"'{self.name}' = {value!r} is not one of {', '.join(self.allowed)}"
        return None

    def descriptor(self) -> ParameterDescriptor:
        return descriptor(self.description, self.allowed, self.read_only)


def _type_name(kind: type) -> str:
    return {
        float: "a double",
        int: "an integer",
        bool: "a bool (true/false)",
        str: "a string",
        list: "a list",
    }.get(kind, kind.__name__)


def descriptor(
    description: str, allowed: Range | tuple[str, ...] | None, read_only: bool
) -> ParameterDescriptor:
    """A descriptor whose description always carries the full rule, and a range when one
    closed pair of bounds expresses it (an open bound like "> 0" is in the description only)."""
    rule = ""
    result = ParameterDescriptor(read_only=read_only)
    if isinstance(allowed, Range):
        rule = allowed.describe()
        closed_low = not allowed.low_open or allowed.low == -math.inf
        closed_high = not allowed.high_open or allowed.high == math.inf
        if closed_low and closed_high:
            if allowed.integer:
                low = int(max(allowed.low, -(1 << 63)))
                high = int(min(allowed.high, (1 << 63) - 1))
                result.integer_range = [IntegerRange(from_value=low, to_value=high, step=0)]
            else:
                result.floating_point_range = [
                    FloatingPointRange(
                        from_value=float(allowed.low), to_value=float(allowed.high), step=0.0
                    )
                ]
    elif isinstance(allowed, tuple):
        rule = "one of " + " | ".join(allowed)
    result.description = f"{description}; allowed: {rule}" if rule else description
    if not read_only:
        result.additional_constraints = "may change at run time: applied from the next step"
    return result
