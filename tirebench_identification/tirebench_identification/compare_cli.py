"""``tirebench compare BAG... --holdout BAG...``: every friction model fitted and validated, with a
verdict.

Fits each model (default: all five of docs/model.md §3) on the first group of
bags, validates on the held-out bags, and writes ``report.md`` with the
verdict table, the figures and one fitted parameter file per model into
``--out`` (docs/identification.md explains the rules of the verdict).

Exit status: 0 report written; 1 failed; 2 bad arguments or bags.
"""

from __future__ import annotations

import argparse
import sys

from tirebench_model.cli_flags import add_out_option, add_params_option

from .cli_common import EXIT_OK, CommandError, bench_for, fail, load_runs
from .friction_observation import OBSERVATION_METHODS, ObservationError, observe_friction
from .model_comparison import ALL_MODELS, compare_models
from .model_comparison_report import write_comparison_report


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tirebench compare", description=__doc__.split("\n\n")[0])
    parser.add_argument("bags", nargs="+", help="bags to fit on")
    parser.add_argument(
        "--holdout", nargs="+", required=True, help="bags to validate on (not fitted)"
    )
    parser.add_argument(
        "--models", default=",".join(ALL_MODELS), help="comma-separated models to compare"
    )
    add_params_option(
        parser,
        default=None,
        help="parameter set (name or file); default: the one in the first bag",
        deprecated=("--bench",),
    )
    parser.add_argument(
        "--mu", default="auto", choices=OBSERVATION_METHODS, help="how μ is observed"
    )
    add_out_option(parser, default="comparison", help="report directory")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        models = [m.strip() for m in args.models.split(",") if m.strip()]
        unknown = [m for m in models if m not in ALL_MODELS]
        if unknown or not models:
            raise CommandError(
                f"--models: unknown {', '.join(unknown) or '(none given)'}; one of "
                f"{', '.join(ALL_MODELS)}"
            )
        training_runs = load_runs(args.bags)
        holdout_runs = load_runs(args.holdout)
        bench = bench_for(training_runs, args.params)
        try:
            training = [observe_friction(r, args.mu, roller=bench) for r in training_runs]
            holdout = [observe_friction(r, args.mu, roller=bench) for r in holdout_runs]
        except ObservationError as error:
            raise CommandError(str(error)) from error
        comparison = compare_models(training, holdout, bench, models)
        path = write_comparison_report(comparison, args.out)
        print(comparison.table())
        print()
        print(comparison.verdict)
        print(f"report written to {path}")
        return EXIT_OK
    except (CommandError, ValueError, RuntimeError) as error:
        return fail("tirebench compare", error)


if __name__ == "__main__":
    sys.exit(main())
