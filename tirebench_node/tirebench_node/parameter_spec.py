"""How one ROS parameter of a tirebench node is shown to ROS tools: its descriptor.

What a parameter is — default, meaning, allowed values, read-only — and its
check are ROS-free (:class:`tirebench_params.node_parameter.NodeParameter`,
re-exported here), so the launcher judges a value as the node will.  This
module gives ROS tools the :func:`descriptor` a node declares it with (the
full rule in the description always; a ``floating_point_range`` /
``integer_range`` when one closed pair of bounds says it all).  Declaring one
on a node is :mod:`tirebench_node.node_parameters`' business.
"""

from __future__ import annotations

import math

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from tirebench_params.node_parameter import NodeParameter, ParameterDefault, ParameterTable
from tirebench_params.ranges import Range

__all__ = [
    "NodeParameter",
    "ParameterDefault",
    "ParameterTable",
    "descriptor",
    "spec_descriptor",
]


def spec_descriptor(spec: NodeParameter[ParameterDefault]) -> ParameterDescriptor:
    """The descriptor ``spec`` is declared with."""
    return descriptor(spec.description, spec.allowed, spec.read_only)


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
