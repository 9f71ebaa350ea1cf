"""What every bench node's parameter table shares: the bench keys, ``parameter_set``, the runtime's.

Every bench node (plant, driver, trajectory, controller) takes the bench set
as parameters (:mod:`tirebench_plant.bench_parameters`): ``parameter_set``
names it, and any key of the set (``supply_voltage``, ``friction.preset``)
overrides its value.  :func:`bench_node_table` makes a node's
:class:`~tirebench_params.node_parameter.ParameterTable` from its own
parameters: with ``parameter_set``, the bench keys and the lifeline and
real-time parameters every node has (:mod:`tirebench_node.runtime_parameters`).
ROS-free, so the launcher checks a launch with the tables the nodes declare from.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping

from tirebench_model.parameters import BenchParameters
from tirebench_node.runtime_parameters import RUNTIME_SPECS
from tirebench_params.node_parameter import NodeParameter, ParameterDefault, ParameterTable

PARAMETER_SET = NodeParameter(
    "parameter_set",
    "bench",
    "bench parameter set: a shipped name or a YAML path; "
    "ignored when a complete set comes with --params-file",
)


def bench_keys() -> tuple[str, ...]:
    """The bench set's top-level keys (``friction.*`` besides): its ``name`` and every field."""
    return ("name",) + tuple(
        f.name for f in dataclasses.fields(BenchParameters) if f.name != "friction"
    )


def bench_node_table(
    node: str,
    own: Iterable[NodeParameter[ParameterDefault]],
    families: tuple[str, ...] = (),
) -> ParameterTable:
    """The table of a bench node whose own parameters are ``own`` (module docstring)."""
    return ParameterTable(node, tuple(own), families, bench_keys()).with_parameters(
        (PARAMETER_SET,), RUNTIME_SPECS
    )


def bench_values(table: ParameterTable, values: Mapping[str, object]) -> dict[str, object]:
    """The bench keys among a node's ``values`` (its own parameters and families left out)."""
    own = table.by_name()
    return {
        name: value
        for name, value in values.items()
        if name not in own and not name.startswith(table.families) and table.is_bench_key(name)
    }
