"""How a tirebench node declares, validates and changes its ROS parameters.

Declared, with descriptors: nodes are created *without* rclpy's automatic
declaration of overrides; every parameter a node uses is declared here with
its effective value (an override from the command line or a
``--params-file``, else its default), a description with its symbol and unit
and the allowed range (:mod:`tirebench_node.parameter_spec`).  Everything a
node cannot change while it runs is ``read_only``; rclpy refuses a set of
those with its reason.  A value that is not allowed stops the node at start
with the parameter's name, its value, the allowed range and the parameter
files it came from; so does an override that names no parameter of the node
(a misspelt ``-p``).  How a node reads the bench from its parameters is
:mod:`tirebench_plant.bench_parameters`.

Changed at run time: the parameters a node can apply (:class:`NodeParameter`
with ``read_only=False``) are checked by the same :meth:`NodeParameter.problem`
as at start-up, in the node's set-parameters callback (:func:`install_validator`),
which returns the reason of a refusal to the caller (``ros2 param set`` prints it).
An accepted change is announced on ``parameter_changes`` with the step it applies
from (:class:`ChangeAnnouncer`).
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Mapping, Sequence
from typing import TypeVar

from rcl_interfaces.msg import ParameterEvent, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from tirebench_node import topics
from tirebench_node.parameter_spec import (
    NodeParameter,
    ParameterDefault,
    descriptor,
    spec_descriptor,
)
from tirebench_node.run_notices import RunNotices
from tirebench_node.runtime_parameters import CONTROL_PERIOD, MODE, MODES, RUNTIME_PARAMETERS
from tirebench_node.stamps import stamp_from_seconds
from tirebench_params.parameter_file import ROS_BUILTIN_PARAMETERS, ParameterValue
from tirebench_params.ranges import ParameterError, Range

# The parameter's own definition lives in parameter_spec; the nodes import it from here.
__all__ = [
    "CONTROL_PERIOD",
    "MODE",
    "MODES",
    "ChangeAnnouncer",
    "NodeParameter",
    "check_overrides_used",
    "declare",
    "declare_mode_and_period",
    "declare_spec",
    "declare_parameter",
    "declare_spec",
    "descriptor",
    "install_validator",
    "overrides",
    "parameter_files",
    "runtime_check",
    "source_of",
]

#: The value type of the parameter being declared.
DeclaredT = TypeVar("DeclaredT", bound=ParameterDefault)

#: The ``--params-file`` files of this process (set by
#: :func:`tirebench_node.node_runtime.run_node`),
#: named in every start-up error.
parameter_files: list[str] = []


# ---------------------------------------------------------------------------
# start-up


def overrides(node: Node) -> dict[str, ParameterValue]:
    """The values the command line and the params files give this node (not yet declared)."""
    return {
        name: parameter.value
        for name, parameter in node._parameter_overrides.items()
        if parameter.type_ != Parameter.Type.NOT_SET
    }


def declare_parameter(
    node: Node, spec: NodeParameter[DeclaredT], value: DeclaredT | None = None
) -> DeclaredT:
    """Declare ``spec`` with the override, else ``value``, else its default; validated first.

    Returns:
        The declared value: of the default's type (the check refuses any other).

    Raises:
        ParameterError: the value is not allowed (the same check as at run time).
    """
    given = overrides(node)
    chosen = spec.coerce(
        given[spec.name] if spec.name in given else (spec.default if value is None else value)
    )
    problem = spec.problem(chosen)
    if problem is not None:
        raise ParameterError([problem], source_of(node))
    # rclpy keeps the value it was given: the one just checked.
    return node.declare_parameter(
        spec.name, chosen, spec_descriptor(spec), ignore_override=True
    ).value


def declare(
    node: Node,
    name: str,
    default: DeclaredT,
    description: str = "",
    *,
    allowed: Range | tuple[str, ...] | None = None,
    read_only: bool = True,
) -> DeclaredT:
    """Declare a read-only node parameter (or return it if already declared)."""
    if node.has_parameter(name):
        return node.get_parameter(name).value
    return declare_parameter(node, NodeParameter(name, default, description, allowed, read_only))


def declare_spec(node: Node, spec: NodeParameter[DeclaredT]) -> DeclaredT:
    """Declare ``spec`` (or return its value if already declared)."""
    if node.has_parameter(spec.name):
        return node.get_parameter(spec.name).value
    return declare_parameter(node, spec)


def source_of(node: Node) -> str:
    where = f"the parameters of {node.get_fully_qualified_name()}"
    return f"{where} (--params-file {', '.join(parameter_files)})" if parameter_files else where


def check_overrides_used(node: Node) -> None:
    """Every override names a declared parameter (a misspelt ``-p`` stops the node)."""
    # The lifeline's and real-time ones are declared by node_runtime.run_node once it is built.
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


def declare_mode_and_period(node: Node) -> tuple[str, float]:
    """The ``mode`` (lockstep | realtime) and ``control_period`` [s] every bench node takes."""
    return declare_parameter(node, MODE), float(declare_parameter(node, CONTROL_PERIOD))


# ---------------------------------------------------------------------------
# run time


def install_validator(
    node: Node,
    check: Callable[[Parameter], str | None],
    accept: Callable[[Sequence[Parameter]], None],
    announcer: ChangeAnnouncer | None = None,
) -> None:
    """Refuse a change ``check`` finds a problem with (the reason goes back to the caller);
    hand an accepted batch to ``accept`` (which stages it for the next step).  With an
    ``announcer``, the values in force are remembered (the change is listed as old -> new)
    and a refusal during a run is one of the run's notices."""

    def on_set(parameters: list[Parameter]) -> SetParametersResult:
        # rclpy runs this for declarations too (before the parameter exists): a parameter
        # declared after the validator (the lifeline's, by node_runtime.run_node) is not a change.
        changes = [p for p in parameters if node.has_parameter(p.name)]
        for parameter in changes:
            problem = check(parameter)
            if problem is not None:
                node.get_logger().warn(f"parameter change refused: {problem}")
                if announcer is not None:
                    announcer.refused(parameter, problem)
                return SetParametersResult(successful=False, reason=problem)
        if changes:
            if announcer is not None:
                announcer.remember(changes)
            accept(changes)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)


def runtime_check(
    specs: Mapping[str, NodeParameter[ParameterDefault]],
) -> Callable[[Parameter], str | None]:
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
    run metadata and the report.  With the node's :class:`RunNotices`, each change
    is also one of its run's notices (``step K: NODE NAME OLD -> NEW``) and so is a
    change refused while ``running()`` says a maneuver runs; ``publish_now`` sends
    the node's diagnostics at once with them (the launcher's verdict lists them).
    """

    def __init__(
        self,
        node: Node,
        notices: RunNotices | None = None,
        publish_now: Callable[[], None] = lambda: None,
        running: Callable[[], bool] = lambda: False,
        step: Callable[[], int | None] = lambda: None,
    ) -> None:
        self.node = node
        self.notices = notices
        self.publish_now = publish_now
        self.running = running
        self.step = step
        self.old: dict[str, ParameterValue] = {}  # in force before the staged changes
        self.publisher = node.create_publisher(
            ParameterEvent, topics.PARAMETER_CHANGES, topics.BENCH_QOS
        )

    def remember(self, parameters: Sequence[Parameter]) -> None:
        """The values in force before ``parameters`` (accepted, staged) apply."""
        for parameter in parameters:
            self.old.setdefault(parameter.name, self.node.get_parameter(parameter.name).value)

    def refused(self, parameter: Parameter, problem: str) -> None:
        """A refused change: one of the run's notices while a maneuver runs."""
        if self.notices is None or not self.running():
            return
        self.notices.refuse(
            self.step(), f"parameter change {parameter.name} = {parameter.value!r}", problem
        )
        self.publish_now()

    def announce(self, parameters: Sequence[Parameter], step: int, bench_time: float) -> None:
        event = ParameterEvent(
            node=self.node.get_fully_qualified_name(),
            changed_parameters=[p.to_parameter_msg() for p in parameters],
        )
        event.stamp = stamp_from_seconds(bench_time)
        self.publisher.publish(event)
        lines = []
        for parameter in parameters:
            old = self.old.get(parameter.name, "?")
            self.old[parameter.name] = parameter.value  # a second change in the batch follows it
            if self.notices is not None:
                self.notices.changed(
                    step, self.node.get_fully_qualified_name(), parameter.name, old, parameter.value
                )
            lines.append(f"{parameter.name} {old!r} -> {parameter.value!r}")
        for parameter in parameters:
            self.old.pop(parameter.name, None)
        self.node.get_logger().info(
            f"parameter change applies from step {step} (t = {bench_time:.6g} s): "
            + ", ".join(lines)
        )
        self.publish_now()
