"""Fitted and calibrated parameters written as the parameter files the nodes load.

The output is a complete bench parameter set in the ROS 2 parameter-file
format of :mod:`tirebench_model.parameters` (``/**: ros__parameters:`` with a
``name``), so that

- :func:`tirebench_model.parameters.load_parameter_set` loads it, and
- every node takes it unchanged with ``--ros-args --params-file FILE``: a
  file with a ``name`` key is a complete set, which
  :func:`tirebench_plant.bench_parameters.bench_parameters` uses as it is.

The friction block carries every value of the fitted model (no ``preset``),
so the file does not depend on the preset files.  A comment header records
where the values come from: the runs, the fit and its uncertainties.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from tirebench_model.parameters import BenchParameters, load_parameter_set, parameters_to_mapping


def _plain(value: object) -> object:
    """numpy scalars and nested mappings as plain YAML-safe Python values."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (np.floating, float)):
        return float(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    return value


def parameter_file_text(params: BenchParameters, header: str = "") -> str:
    """``params`` as a ROS 2 parameter file, with ``header`` as comment lines on top."""
    document = {"/**": {"ros__parameters": _plain(parameters_to_mapping(params))}}
    comment = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    return comment + yaml.safe_dump(
        document, sort_keys=False, default_flow_style=False, allow_unicode=True
    )


def write_parameter_file(params: BenchParameters, path: str | Path, header: str = "") -> Path:
    """Write the file and check that it loads back to ``params`` (raises if it would not)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(parameter_file_text(params, header), encoding="utf-8")
    loaded = load_parameter_set(target)
    if loaded != params:
        raise RuntimeError(
            f"{target} does not load back to the parameters written (a value does not round-trip)"
        )
    return target
