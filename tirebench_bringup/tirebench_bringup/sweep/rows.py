"""A sweep run's row: what :func:`tirebench_bringup.sweep.runs.execute` returns, and its columns.

A row is a plain dict (picklable, for a Dask worker; JSON in the cache): the table's
cells by column name — ``status``, ``reason``, feasibility, the verdict's columns, every
docs/model.md §6 metric column (:func:`metric_columns`), ``notes``, ``elapsed_s`` — plus
``verdict_record`` (the verdict as its string map) and, when kept, ``series`` (per-sample
arrays by closed-loop series name).  The engine adds ``run``, ``run_key``, the run's axis
columns and ``cached``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from tirebench_control.metrics import EnergyBalance, ErrorMetrics, RunMetrics

#: Per-sample arrays of a run, by closed-loop series name (``SERIES_UNITS``).
Series = dict[str, NDArray[np.float64]]
#: One table cell: text, a number, a flag, or None (no value: NaN in the table).
Cell = str | float | int | bool | None
#: A row: cells by column, the verdict record (a string map) and the kept series.
Row = dict[str, Cell | dict[str, str] | Series]

#: The RunMetrics fields that are :class:`ErrorMetrics` (each a group of columns).
_ERROR_FIELDS = ("roller_speed_error", "slip_velocity_error", "current_error")


def metric_columns() -> tuple[str, ...]:
    """The §6 metric columns of a row (:func:`flatten_metrics` of a RunMetrics), in order."""
    out: list[str] = []
    for f in dataclasses.fields(RunMetrics):
        if f.name == "energy":
            out += [f"energy_{g.name}" for g in dataclasses.fields(EnergyBalance)]
        elif f.name in _ERROR_FIELDS:
            out += [f"{f.name}_{g.name}" for g in dataclasses.fields(ErrorMetrics)]
        else:
            out.append(f.name)
    return tuple(out)


def flatten_metrics(metrics: RunMetrics) -> dict[str, float]:
    """A RunMetrics as flat columns (``slip_velocity_error_rms``, ``energy_residual``, ...)."""
    out: dict[str, float] = {}
    for f in dataclasses.fields(metrics):
        value = getattr(metrics, f.name)
        if dataclasses.is_dataclass(value):
            prefix = "energy" if f.name == "energy" else f.name
            for g in dataclasses.fields(value):
                out[f"{prefix}_{g.name}"] = float(getattr(value, g.name))
        else:
            out[f.name] = float(value)
    return out
