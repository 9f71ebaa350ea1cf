"""What the identification commands share: loading bags, choosing the bench, reporting errors."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from tirebench_plant.parameters import BenchParameters, ParameterError, load_parameter_set

from .run_data import RunDataError, RunRecord, load_run

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class CommandError(RuntimeError):
    """A command cannot run; ``exit_code`` is its exit status."""

    def __init__(self, message: str, exit_code: int = EXIT_USAGE) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def load_runs(paths: Sequence[str | Path]) -> list[RunRecord]:
    """Every bag as a run (names made unique by their position if two bags share a directory
    name)."""
    runs = []
    for path in paths:
        try:
            runs.append(load_run(path))
        except (RunDataError, OSError, ValueError) as error:
            raise CommandError(f"{path}: {error}") from error
    names = [r.name for r in runs]
    for k, run in enumerate(runs):
        if names.count(run.name) > 1:
            run.name = f"{run.name}#{k}"
    return runs


def bench_for(runs: Sequence[RunRecord], given: str | None) -> BenchParameters:
    """The parameter set given on the command line (name or file), else the first run's."""
    if given:
        try:
            return load_parameter_set(given)
        except ParameterError as error:
            raise CommandError(f"--bench/--params {given}: {error}") from error
    for run in runs:
        if run.parameters is not None:
            return run.parameters
    raise CommandError(
        "the bags do not say which bench they were recorded on (no parameter set in their run "
        "metadata): give one with --bench"
    )


def fail(prog: str, error: Exception) -> int:
    code = error.exit_code if isinstance(error, CommandError) else EXIT_FAILED
    print(f"{prog}: {error}", file=sys.stderr)
    return code
