"""What the identification commands share: loading bags, choosing the bench, reporting errors."""

from __future__ import annotations

import re
import sys
from collections.abc import Sequence
from pathlib import Path

from tirebench_model.parameters import BenchParameters, ParameterError, load_parameter_set

from .run_data import RunDataError, RunRecord, load_run

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class CommandError(RuntimeError):
    """A command cannot run; ``exit_code`` is its exit status."""

    def __init__(self, message: str, exit_code: int = EXIT_USAGE) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def load_runs(paths: Sequence[str | Path]) -> list[RunRecord]:
    """Every bag as a run; two bags of the same directory name (``runs/a/bag``, ``runs/b/bag``)
    are told apart by their parent directories (``a_bag``, ``b_bag``): the names become file
    names of figures, so they are kept to letters, digits, ``-``, ``_`` and ``.``."""
    runs = []
    for path in paths:
        try:
            runs.append(load_run(path))
        except (RunDataError, OSError, ValueError) as error:
            raise CommandError(f"{path}: {error}") from error
    for run, name in zip(runs, unique_run_names(paths, [r.name for r in runs]), strict=True):
        run.name = name
    return runs


def _file_safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_") or "run"


def unique_run_names(paths: Sequence[str | Path], names: Sequence[str]) -> list[str]:
    """``names`` made unique and file-name safe, by adding as many parent directories of each
    path as it takes (then the position, for the same path given twice)."""
    resolved = [Path(p).resolve().parts for p in paths]
    result = [_file_safe(n) for n in names]
    for depth in range(1, max((len(p) for p in resolved), default=0)):
        groups: dict[str, list[int]] = {}
        for k, name in enumerate(result):
            groups.setdefault(name, []).append(k)
        extend = [
            k
            for members in groups.values()
            if len(members) > 1 and len({resolved[k] for k in members}) > 1
            for k in members
        ]
        if not extend:
            break
        for k in extend:
            result[k] = _file_safe("_".join([*resolved[k][-1 - depth : -1], names[k]]))
    clashing = {name for name in result if result.count(name) > 1}
    return [f"{name}_{k}" if name in clashing else name for k, name in enumerate(result)]


def bench_for(runs: Sequence[RunRecord], given: str | None) -> BenchParameters:
    """The parameter set given on the command line (name or file), else the first run's."""
    if given:
        try:
            return load_parameter_set(given)
        except ParameterError as error:
            raise CommandError(f"--params {given}: {error}") from error
    for run in runs:
        if run.parameters is not None:
            return run.parameters
    raise CommandError(
        "the bags do not say which bench they were recorded on (no parameter set in their run "
        "metadata): give one with --params"
    )


def fail(prog: str, error: Exception) -> int:
    code = error.exit_code if isinstance(error, CommandError) else EXIT_FAILED
    print(f"{prog}: {error}", file=sys.stderr)
    return code
