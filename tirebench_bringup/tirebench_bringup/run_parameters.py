"""The bench a recorded run ran with: its :class:`BenchParameters`, from the bag or a given set.

In order of precedence: a set given by the user (``--params``); the plant's
effective parameters the bag stores (recorded by the launcher after its
``--set`` overrides, or read from the plant node by ``tirebench record``);
the parameter set text the bag stores; the set the bag names.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import yaml

from tirebench_bag import Bag
from tirebench_bringup.run_analysis import AnalysisError, one_line
from tirebench_model.parameters import (
    BenchParameters,
    ParameterError,
    flatten_mapping,
    load_parameter_set,
    parameter_set_file,
    parameter_set_from_text,
    parameters_from_mapping,
)

#: The bench keys of a node's effective parameters (``friction.*`` are matched by prefix).
_BENCH_KEYS = {f.name for f in dataclasses.fields(BenchParameters)} - {"friction"}


def _bench_values(configured: Mapping[str, object]) -> dict[str, object]:
    """The bench keys of a node's effective parameters; a node started with ``parameter_set`` and
    single overrides (no params file) holds only those, so they go over that set's values, as the
    node itself applies them (tirebench_node.node_parameters)."""
    values = {k: v for k, v in configured.items() if k in _BENCH_KEYS or k.startswith("friction.")}
    if "name" in values:
        return values
    document = yaml.safe_load(
        parameter_set_file(str(configured.get("parameter_set") or "bench")).read_text()
    )
    base: dict[str, object] = flatten_mapping(
        document["/**"]["ros__parameters"]
        if "/**" in document
        else next(iter(document.values()))["ros__parameters"]
    )
    if "friction.preset" in values or "friction.model" in values:
        base = {k: v for k, v in base.items() if not k.startswith("friction.")}
    base.update(values)
    return base


def _from_effective_parameters(bag: Bag, configured: Mapping[str, object]) -> BenchParameters:
    try:
        return parameters_from_mapping(
            _bench_values(configured), source=f"effective plant parameters stored in {bag.path}"
        )
    except (
        ParameterError,
        KeyError,
        TypeError,
        StopIteration,
        OSError,
        yaml.YAMLError,
    ) as error:
        raise AnalysisError(
            f"bag {bag.path}: its effective plant parameters are not valid ({error}); "
            "give a set with --params"
        ) from error


def _from_stored_set(bag: Bag, text: str, name: str) -> BenchParameters:
    """The set text the bag stores; else the set it names, when that one loads."""
    try:
        return parameter_set_from_text(text, f"parameter set stored in {bag.path}")
    except ParameterError as error:
        stored_error = error
    if name:
        try:
            return load_parameter_set(name)
        except ParameterError:
            pass
    raise AnalysisError(
        f"bag {bag.path}: its stored parameter set cannot be read ({stored_error}); "
        "give one with --params"
    )


def bench_parameters_of(bag: Bag, override: str | None = None) -> BenchParameters:
    """The run's BenchParameters: ``override`` (set name or file), else the set stored in the bag.

    Raises:
        AnalysisError: neither is available or valid.
    """
    if override:
        try:
            return load_parameter_set(override)
        except (
            ParameterError,
            OSError,
            UnicodeDecodeError,
            yaml.YAMLError,
            ValueError,
            TypeError,
        ) as error:
            raise AnalysisError(f"parameter set {override!r}: {one_line(error)}") from error
    run = bag.run
    try:
        configured = (
            run.effective_configuration.get("nodes", {}).get("plant") if run is not None else None
        )
    except (ValueError, AttributeError, yaml.YAMLError) as error:
        raise AnalysisError(
            f"bag {bag.path}: its recorded configuration is not readable ({one_line(error)}); "
            "give a set with --params"
        ) from error
    if configured:
        # The plant's effective parameters: recorded by the launcher (after --set overrides), or
        # read from the plant node by the recorder (`tirebench record`).
        return _from_effective_parameters(bag, configured)
    if run is not None and run.parameter_set_yaml:
        return _from_stored_set(bag, run.parameter_set_yaml, run.parameter_set)
    if run is not None and run.parameter_set:
        try:
            return load_parameter_set(run.parameter_set)
        except ParameterError as error:
            raise AnalysisError(
                f"bag {bag.path}: parameter set {run.parameter_set!r}: {error}"
            ) from error
    raise AnalysisError(
        f"bag {bag.path} does not say which bench parameter set it ran with; give one with --params"
    )
