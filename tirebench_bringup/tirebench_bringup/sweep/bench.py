"""The bench of a sweep run: its parameter set, with the run's ``params.*`` values over it.

One loader for both the spec check (:mod:`.spec`, which refuses a bad value before any
run starts) and the run itself (:mod:`.runs`).
"""

from __future__ import annotations

from collections.abc import Mapping

from tirebench_model.parameters import (
    BenchParameters,
    load_parameter_set,
    parameter_set_file,
    parameters_from_mapping,
    parameters_to_mapping,
)


def bench_parameters(
    parameter_set: str, overrides: Mapping[str, float] | None = None
) -> BenchParameters:
    """The parameter set, with bench values overridden (validated by the one loader).

    Raises:
        ParameterError: the set or an overridden value is not valid (docs/model.md §7).
    """
    params = load_parameter_set(parameter_set)
    if not overrides:
        return params
    mapping = parameters_to_mapping(params)
    mapping.update(overrides)
    return parameters_from_mapping(
        mapping,
        base_directory=parameter_set_file(parameter_set).parent,
        source=f"parameter set {params.name!r} with {', '.join(sorted(overrides))} overridden",
    )
