"""``tirebench fit BAG... --model M [--out FILE]``: fit one friction model to recorded runs.

Static maps (burckhardt, magic_formula) are fitted to the runs' quasi-static
μ–λ points; dynamic models (the LuGre family) first to those points, then to
the time series (simulating the model along the recorded s and ω1).  The
report (parameters with standard errors, correlations, residual
diagnostics) goes to stdout; the fitted bench — the geometry and motor of
the bench the runs were recorded with (or ``--params``), the fitted friction —
to ``--out`` as a complete parameter file the nodes load with
``--params-file``.

μ: ``--mu auto`` (default) takes the recorded μ when the bag says it is
measured or simulated, and recomputes it from the roller (I2, C_ax, B2 of the
bench; calibrate them first) when it is estimated.

Exit status: 0 fitted; 1 the fit failed; 2 bad arguments or bags.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from tirebench_model.cli_flags import add_out_option, add_params_option
from tirebench_model.friction import registry
from tirebench_model.parameters import ParameterError, load_friction_preset

from .cli_common import EXIT_OK, CommandError, bench_for, fail, load_runs
from .friction_fit import fit_friction
from .friction_observation import OBSERVATION_METHODS, ObservationError, observe_friction
from .model_parameters import FIT_KINDS, FitSetupError, default_start
from .parameter_set_writer import write_parameter_file


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tirebench fit", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "bags", nargs="+", help="bag directories (or .mcap files) of identification runs"
    )
    # The registry at parse time: a model registered after import (a plugin) can be fitted.
    parser.add_argument("--model", required=True, choices=registry.model_names())
    add_out_option(parser, help="fitted parameter file (default fitted_<model>.yaml)")
    add_params_option(
        parser,
        default=None,
        help="parameter set (name or file) for geometry and the roller's calibration; "
        "default: the one recorded in the first bag",
        deprecated=("--bench",),
    )
    parser.add_argument(
        "--start",
        help="start values: a friction preset name or file (default: the bench's own "
        "values for its model's family, else a shipped preset)",
    )
    parser.add_argument(
        "--kind",
        choices=FIT_KINDS,
        help="static (quasi-static points) or dynamic (time series); "
        "default dynamic for LuGre models",
    )
    parser.add_argument(
        "--free", help="comma-separated parameters to fit (default: see docs/identification.md)"
    )
    parser.add_argument(
        "--mu", default="auto", choices=OBSERVATION_METHODS, help="how μ is observed"
    )
    parser.add_argument(
        "--name", help="name of the fitted parameter set (default <bench>_<model>_fitted)"
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        runs = load_runs(args.bags)
        bench = bench_for(runs, args.params)
        try:
            start = (
                load_friction_preset(args.start, model=args.model)
                if args.start
                else default_start(args.model, bench.friction)
            )
        except ParameterError as error:
            raise CommandError(f"--start {args.start}: {error}") from error
        try:
            observations = [observe_friction(run, args.mu, roller=bench) for run in runs]
        except ObservationError as error:
            raise CommandError(str(error)) from error
        free = (
            [name.strip() for name in args.free.split(",") if name.strip()] if args.free else None
        )
        try:
            fit = fit_friction(observations, bench, start, kind=args.kind, free=free)
        except FitSetupError as error:
            raise CommandError(str(error)) from error
        print(fit.report())
        name = args.name or f"{bench.name}_{args.model}_fitted"
        fitted = dataclasses.replace(bench, name=name, friction=fit.friction)
        header = "\n".join(
            [
                f"Fitted by: tirebench fit {' '.join(args.bags)} --model {args.model}",
                "",
                *fit.report().splitlines(),
            ]
        )
        path = write_parameter_file(fitted, args.out or f"fitted_{args.model}.yaml", header)
        print(f"fitted parameter set {name!r} written to {path}")
        return EXIT_OK
    except (CommandError, ValueError, RuntimeError) as error:
        return fail("tirebench fit", error)


if __name__ == "__main__":
    sys.exit(main())
