"""``tirebench calibrate BAG...``: the bench's parameters from the calibration procedures' runs.

Recognises the runs by their procedure (the bag's maneuver name: locked_rotor,
free_spin, coast_down — procedures/calibration.yaml) and fits, in that order,
R and L; K_f, K_m and B; I2, C_ax and B2 (docs/identification.md).  Prints
the calibration and writes the calibrated bench — the nominal set (the one
recorded in the bags, or ``--params``) with the calibrated values — as a
complete parameter file.

Exit status: 0 calibrated; 1 a fit failed; 2 bad arguments or bags.
"""

from __future__ import annotations

import argparse
import sys

from tirebench_model.cli_flags import add_out_option, add_params_option

from .calibration_fit import CalibrationError, calibrate_bench
from .cli_common import EXIT_OK, CommandError, bench_for, fail, load_runs
from .parameter_set_writer import write_parameter_file


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tirebench calibrate", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument(
        "bags", nargs="+", help="bag directories of calibration runs (one per procedure)"
    )
    add_params_option(
        parser,
        default=None,
        help="nominal parameter set (name or file); default: the one in the bags",
        deprecated=("--bench",),
    )
    add_out_option(parser, default="calibrated_bench.yaml", help="calibrated parameter file")
    parser.add_argument("--name", help="name of the calibrated set (default <nominal>_calibrated)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        runs = load_runs(args.bags)
        nominal = bench_for(runs, args.params)
        try:
            calibration = calibrate_bench(runs, nominal, name=args.name)
        except CalibrationError as error:
            raise CommandError(str(error)) from error
        report = calibration.report()
        print(report)
        header = "\n".join(
            [f"Calibrated by: tirebench calibrate {' '.join(args.bags)}", "", *report.splitlines()]
        )
        path = write_parameter_file(calibration.parameters, args.out, header)
        print(f"calibrated parameter set {calibration.parameters.name!r} written to {path}")
        return EXIT_OK
    except (CommandError, ValueError, RuntimeError) as error:
        return fail("tirebench calibrate", error)


if __name__ == "__main__":
    sys.exit(main())
