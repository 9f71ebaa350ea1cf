"""The bench parameters as ROS parameters: how every bench node reads and declares its bench.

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
parameter's name, its value and the allowed range.  Every key is declared
read-only with its symbol, unit and range (:func:`declare_bench`).

This module joins the bench model (:mod:`tirebench_model`) to the node layer's
parameter mechanism (:mod:`tirebench_node.node_parameters`), which itself
knows no physics.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from pathlib import Path

from rclpy.node import Node
from rclpy.parameter import Parameter

from tirebench_model.friction import registry
from tirebench_model.friction.lugre import LOAD_DISTRIBUTIONS
from tirebench_model.parameters import (
    FRICTION_MODELS,
    BenchParameters,
    FrictionParameters,
    ParameterError,
    flatten_mapping,
    parameter_set_file,
    parameters_from_mapping,
    parameters_to_mapping,
)
from tirebench_node.node_parameters import declare, descriptor, overrides, source_of
from tirebench_params.parameter_file import (
    ROS_BUILTIN_PARAMETERS,
    ParameterValue,
    bench_block,
    read_parameter_file,
)
from tirebench_params.ranges import Range

PARAMETER_SET = "parameter_set"


def _raw_parameter_set(name_or_path: str) -> tuple[dict[str, ParameterValue], Path]:
    """The flattened ``ros__parameters`` of a shipped set or a file, unvalidated."""
    try:
        path = parameter_set_file(name_or_path)
    except ParameterError as error:
        raise ParameterError(
            [f"'{PARAMETER_SET}': {problem}" for problem in error.problems]
        ) from None
    return bench_block(read_parameter_file(path)), path.resolve().parent


def bench_parameters(node: Node, own_parameters: Iterable[str]) -> BenchParameters:
    """The bench set this node was started with (see module docstring), declared read-only.

    Every key of the effective set — the file's, the shipped set's defaults,
    the resolved friction preset values — is declared with its symbol, unit
    and range, so ``ros2 param dump`` gives a file that restarts the node
    identically.

    Args:
        node: created without automatic declaration of overrides (with it, the
            overrides are read the same way but keep the descriptors rclpy gave them).
        own_parameters: the node's own parameter names (not bench keys).
    """
    own = set(own_parameters) | {PARAMETER_SET}
    given: dict[str, ParameterValue] = {}
    for name, value in overrides(node).items():
        if name in own or name.split(".")[0] in ROS_BUILTIN_PARAMETERS:
            continue
        given[name] = value
    set_name = declare(
        node,
        PARAMETER_SET,
        "bench",
        "bench parameter set: a shipped name or a YAML path; "
        "ignored when a complete set comes with --params-file",
    )
    if "name" in given:
        params = parameters_from_mapping(given, source=source_of(node))
    else:
        base, directory = _raw_parameter_set(set_name)
        if "friction.preset" in given or "friction.model" in given:
            # Another friction model: the set's own friction values do not apply to it.
            base = {key: value for key, value in base.items() if not key.startswith("friction.")}
        base.update(given)
        params = parameters_from_mapping(
            base,
            base_directory=directory,
            source=f"parameter set {set_name!r} with the overrides of " + source_of(node),
        )
    declare_bench(node, params)
    return params


def bench_descriptions() -> dict[str, tuple[str, Range | tuple[str, ...] | None]]:
    """Description and allowed values of every bench key (flattened name)."""
    found: dict[str, tuple[str, Range | tuple[str, ...] | None]] = {
        "name": ("the parameter set's name", None),
        "friction.model": ("friction model of docs/model.md §3", FRICTION_MODELS),
        "friction.preset": (
            "friction preset the values were resolved from (docs/model.md §7)",
            None,
        ),
        "friction.load_distribution": (
            "normal-load distribution w(ζ) over the patch",
            LOAD_DISTRIBUTIONS,
        ),
    }
    docs = {**_attribute_docs(BenchParameters)}
    for name, allowed in BenchParameters.RANGES.items():
        found[name] = (docs.get(name, f"{allowed.symbol} [{allowed.unit}]"), allowed)
    for family in (registered.record for registered in registry.families()):
        docs = _attribute_docs(family)
        for name, allowed in family.RANGES.items():
            found[f"friction.{name}"] = (
                docs.get(name, f"{allowed.symbol} [{allowed.unit}]"),
                allowed,
            )
    return found


def _attribute_docs(cls: type) -> dict[str, str]:
    """The ``Attributes:`` entries of a dataclass docstring (symbol and unit of each field)."""
    docs: dict[str, str] = {}
    current = None
    for line in (cls.__doc__ or "").splitlines():
        stripped = line.strip()
        head, sep, rest = stripped.partition(": ")
        if (
            sep
            and head.isidentifier()
            and line.startswith(" " * 8)
            and not line.startswith(" " * 12)
        ):
            current = head
            docs[head] = rest
        elif current and stripped and line.startswith(" " * 12):
            docs[current] += " " + stripped
        else:
            current = None if not stripped or not line.startswith(" " * 8) else current
    return docs


def declare_bench(node: Node, params: BenchParameters, prefix: str = "") -> None:
    """Declare every key of ``params`` (read-only) with its effective value."""
    described = bench_descriptions()
    for name, value in flatten_mapping(parameters_to_mapping(params)).items():
        if node.has_parameter(prefix + name):
            continue
        text, allowed = described.get(name, ("", None))
        if (
            isinstance(value, int)
            and not isinstance(value, bool)
            and not (isinstance(allowed, Range) and allowed.integer)
        ):
            value = float(value)
        node.declare_parameter(
            prefix + name, value, descriptor(text, allowed, read_only=True), ignore_override=True
        )


def declare_friction_map(node: Node, prefix: str, friction: FrictionParameters) -> None:
    """Declare a resolved friction block (a node's map μ̂) under ``prefix`` (read-only)."""
    described = bench_descriptions()
    values: dict[str, object] = {"model": friction.model}
    if friction.preset:
        values["preset"] = friction.preset
    values.update(dataclasses.asdict(friction.values))
    for name, value in values.items():
        if node.has_parameter(prefix + name):
            continue
        text, allowed = described.get(f"friction.{name}", ("", None))
        if (
            isinstance(value, int)
            and not isinstance(value, bool)
            and not (isinstance(allowed, Range) and allowed.integer)
        ):
            value = float(value)
        node.declare_parameter(
            prefix + name,
            value,
            descriptor(f"controller's map μ̂: {text}", allowed, read_only=True),
            ignore_override=True,
        )


def hold_at_rating(
    node: Node, name: str, default: float, rating_key: str, params: BenchParameters
) -> None:
    """A safety trip given (or defaulting) above its rating is warned about and held at the rating.

    Rewrites the node's override of ``name`` so that what is then declared —
    and shown by ``ros2 param get`` — is the trip the node enforces.
    """
    given = overrides(node).get(name)
    value = default if given is None else given
    rating = float(getattr(params, rating_key))
    if (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and math.isfinite(value)
        and value > rating
    ):
        node.get_logger().warn(
            f"'{name}' = {value!r} is above '{rating_key}' = {rating:g}: the trip is held at the "
            f"rating ({rating:g}); raise '{rating_key}' in the parameter set only from the data "
            "sheet"
        )
        node._parameter_overrides[name] = Parameter(name, value=rating)
