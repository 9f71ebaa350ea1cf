"""How a tirebench node declares, validates and changes its ROS parameters.

Every node (plant, trajectory, controller, driver) accepts the bench the same
two ways:

1. ``--ros-args --params-file my_bench.yaml``: a complete parameter set in the
   ROS 2 parameter-file format (it has a ``name`` key).  The file alone
   defines the bench; ``-p key:=value`` arguments override single keys.
2. ``-p parameter_set:=NAME_OR_PATH`` (default ``bench``): a shipped set by
   name, or a file by path; bench keys given with ``-p`` (e.g.
   ``-p friction.preset:=cdw2003``) override its values; naming a friction
   ``preset`` or ``model`` replaces the set's whole friction block.

Either way the one loader, :func:`tirebench_model.parameters.parameters_from_mapping`,
validates the result, so a bad value fails the node at start with the
parameter's name, its value and the allowed range.

Declared, with descriptors: nodes are created *without* rclpy's automatic
declaration of overrides; every parameter a node uses is declared here with
its effective value (the parameter set's value when the command line did not
give one), a description with its symbol and unit and the allowed range
(``floating_point_range`` / ``integer_range`` when one closed bound pair says
it all, the full rule in the description always).  Bench physics, the friction
model, mode, period and everything a node cannot change while it runs are
``read_only``; rclpy refuses a set of those with its reason.  An override that
names no parameter of the node is an error at start (a misspelt ``-p``).

Changed at run time: the parameters a node can apply (:class:`NodeParameter`
with ``read_only=False``) are checked by the same :func:`NodeParameter.problem`
as at start-up, in the node's set-parameters callback (:func:`install_validator`),
which returns the reason of a refusal to the caller (``ros2 param set`` prints it).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from tirebench_params.parameter_file import ROS_BUILTIN_PARAMETERS
from tirebench_params.ranges import ParameterError, Range

MODES = ("lockstep", "realtime")

#: The ``--params-file`` files of this process (set by
#: :func:`tirebench_node.node_runtime.run_node`),
#: named in every start-up error.
parameter_files: list[str] = []


@dataclass(frozen=True)
class NodeParameter:
    """One parameter of a node: default, meaning, allowed values, whether it may change.

    Attributes:
        name: the ROS parameter name.
        default: its value when nobody gives one (its type is the parameter's type).
        description: what it is, with its symbol and unit.
        allowed: a numeric range, a tuple of allowed strings, or None (any value of the type).
        read_only: refused at run time (the node cannot apply a change while it runs).
        rule: a further check, returning the problem or None (e.g. a rating).
    """

    name: str
    default: Any
    description: str
    allowed: Range | tuple[str, ...] | None = None
    read_only: bool = True
    rule: Callable[[Any], str | None] | None = None

    def coerce(self, value: Any) -> Any:
        """An integer where a double is expected is that double (``-p period:=1`` is 1.0)."""
        if (
            isinstance(self.default, float)
            and isinstance(value, int)
            and not isinstance(value, bool)
        ):
            return float(value)
        return value

    def problem(self, value: Any) -> str | None:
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
            if not self.allowed.contains(float(value)):
                return (
                    f"'{self.name}' ({self.allowed.symbol}) = {value!r} is outside its allowed "
                    f"range: {self.allowed.describe()}"
                )
        elif isinstance(self.allowed, tuple) and value not in self.allowed:
            return f"'{self.name}' = {value!r} is not one of {', '.join(self.allowed)}"
        if self.rule is not None:
            return self.rule(value)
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


# ---------------------------------------------------------------------------
# start-up


def overrides(node: Node) -> dict[str, Any]:
    """The values the command line and the params files give this node (not yet declared)."""
    return {
        name: parameter.value
        for name, parameter in node._parameter_overrides.items()
        if parameter.type_ != Parameter.Type.NOT_SET
    }


def declare_parameter(node: Node, spec: NodeParameter, value: Any = None) -> Any:
    """Declare ``spec`` with the override, else ``value``, else its default; validated first.

    Raises:
        ParameterError: the value is not allowed (the same check as at run time).
    """
    given = overrides(node)
    chosen = given[spec.name] if spec.name in given else (spec.default if value is None else value)
    chosen = spec.coerce(chosen)
    problem = spec.problem(chosen)
    if problem is not None:
        raise ParameterError([problem], source_of(node))
    node.declare_parameter(spec.name, chosen, spec.descriptor(), ignore_override=True)
    return chosen


def declare(
    node: Node,
    name: str,
    default: Any,
    description: str = "",
    *,
    allowed: Range | tuple[str, ...] | None = None,
    read_only: bool = True,
) -> Any:
    """Declare a read-only node parameter (or return it if already declared)."""
    if node.has_parameter(name):
        return node.get_parameter(name).value
    return declare_parameter(node, NodeParameter(name, default, description, allowed, read_only))


def source_of(node: Node) -> str:
    where = f"the parameters of {node.get_fully_qualified_name()}"
    return f"{where} (--params-file {', '.join(parameter_files)})" if parameter_files else where


def check_overrides_used(node: Node) -> None:
    """Every override names a declared parameter (a misspelt ``-p`` stops the node)."""
    # The lifeline's and real-time ones are declared by node_runtime.run_node once it is built.
    from tirebench_node.node_runtime import RUNTIME_PARAMETERS

    declared = set(node._parameters) | set(RUNTIME_PARAMETERS)
    unknown = [
        name
        for name in overrides(node)
        if name not in declared and name.split(".")[0] not in ROS_BUILTIN_PARAMETERS
    ]
    if unknown:
        problems = []
        for name in unknown:
            close = difflib.get_close_matches(name, sorted(declared), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            problems.append(f"unknown parameter '{name}' for {node.get_name()}{hint}")
        raise ParameterError(problems, source_of(node))


MODE = NodeParameter(
    "mode",
    "lockstep",
    "lockstep: the plant owns simulated time; realtime: a wall-clock period",
    MODES,
)
CONTROL_PERIOD = NodeParameter(
    "control_period", 1e-3, "T, control period [s]", Range("T", "s", low=1e-5, high=1.0)
)


def declare_mode_and_period(node: Node) -> tuple[str, float]:
    """The ``mode`` (lockstep | realtime) and ``control_period`` [s] every bench node takes."""
    return declare_parameter(node, MODE), float(declare_parameter(node, CONTROL_PERIOD))


# ---------------------------------------------------------------------------
# run time


def install_validator(
    node: Node,
    check: Callable[[Parameter], str | None],
    accept: Callable[[Sequence[Parameter]], None],
) -> None:
    """Refuse a change ``check`` finds a problem with (the reason goes back to the caller);
    hand an accepted batch to ``accept`` (which stages it for the next step)."""

    def on_set(parameters: list[Parameter]) -> SetParametersResult:
        # rclpy runs this for declarations too (before the parameter exists): a parameter
        # declared after the validator (the lifeline's, by node_runtime.run_node) is not a change.
        changes = [p for p in parameters if node.has_parameter(p.name)]
        for parameter in changes:
            problem = check(parameter)
            if problem is not None:
                node.get_logger().warn(f"parameter change refused: {problem}")
                return SetParametersResult(successful=False, reason=problem)
        if changes:
            accept(changes)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)


def runtime_check(specs: Mapping[str, NodeParameter]) -> Callable[[Parameter], str | None]:
    """The start-up check of ``specs`` for a runtime change (unknown names are refused)."""

    def check(parameter: Parameter) -> str | None:
        spec = specs.get(parameter.name)
        if spec is None:
            return f"'{parameter.name}' cannot change while the node runs"
        return spec.problem(parameter.value)

    return check


class ChangeAnnouncer:
    """Logs and publishes the accepted changes of a node, with the step they apply from.

    Published on ``parameter_changes`` (an ``rcl_interfaces/ParameterEvent``
    whose ``node`` is this node and whose ``stamp`` is the bench time t_k of the
    step k from which the values hold), recorded by the recorder, listed in the
    run metadata and the report.
    """

    def __init__(self, node: Node) -> None:
        from rcl_interfaces.msg import ParameterEvent

        from tirebench_node import topics

        self.node = node
        self.publisher = node.create_publisher(
            ParameterEvent, topics.PARAMETER_CHANGES, topics.BENCH_QOS
        )

    def announce(self, parameters: Sequence[Parameter], step: int, bench_time: float) -> None:
        from rcl_interfaces.msg import ParameterEvent

        from tirebench_node.stamps import stamp_from_seconds

        event = ParameterEvent(
            node=self.node.get_fully_qualified_name(),
            changed_parameters=[p.to_parameter_msg() for p in parameters],
        )
        event.stamp = stamp_from_seconds(bench_time)
        self.publisher.publish(event)
        text = ", ".join(f"{p.name} = {p.value!r}" for p in parameters)
        self.node.get_logger().info(
            f"parameter change applies from step {step} (t = {bench_time:.6g} s): {text}"
        )
