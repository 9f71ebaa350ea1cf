"""``tirebench check <maneuver> --params <set>``: the feasibility report (docs/model.md §4).

Prints the report of :func:`tirebench_trajectory.feasibility.check_feasibility`
(per limit the worst margin and when; the maneuver's findings; the parameter
set's consistency findings) and exits 0 when the maneuver is feasible, 1 when
it is not, 2 on bad input (unknown set or maneuver, invalid file).

Examples::

    tirebench check ramp                                   # bench, its thesis ramp
    tirebench check constant --params thesis_2008          # infeasible, degenerate map
    tirebench check constant --params bench_physical_motor --maneuver-set bench  # voltage-limited
    tirebench check sinusoid --controller-friction burckhardt_dry_asphalt --json
    tirebench check --list --params bench_physical_motor
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings

import numpy as np

from tirebench_model.cli_flags import DEPRECATED_MANEUVER_SET, add_maneuver_set_option
from tirebench_model.parameters import (
    ParameterError,
    available_parameter_sets,
    load_friction_preset,
    load_parameter_set,
)

from .errors import TrajectoryError
from .feasibility import DEFAULT_PERIOD, check_feasibility
from .maneuver_presets import ManeuverError, default_maneuver_set, load_maneuver_set
from .profiles import SampledProfileWarning

EXIT_FEASIBLE = 0
EXIT_INFEASIBLE = 1
EXIT_USAGE = 2


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tirebench check",
        description="Feasibility report of a maneuver on a bench parameter set (docs/model.md §4).",
        epilog="Exit status: 0 feasible, 1 infeasible, 2 bad input.",
    )
    parser.add_argument(
        "maneuver", nargs="?", help="maneuver name in the maneuver set (see --list)"
    )
    parser.add_argument(
        "--params",
        default="bench",
        help=f"parameter set name ({', '.join(available_parameter_sets())}) or YAML path "
        "(default: bench)",
    )
    add_maneuver_set_option(
        parser,
        help="maneuver set name or YAML path (default: the set named like the parameter set, "
        "else 'bench', the thesis maneuvers)",
        deprecated=DEPRECATED_MANEUVER_SET,
    )
    parser.add_argument(
        "--controller-friction",
        default=None,
        metavar="PRESET",
        help="friction preset (name or path) for the controller's map μ̂ "
        "(default: the parameter set's own friction model)",
    )
    parser.add_argument(
        "--period",
        type=float,
        default=DEFAULT_PERIOD,
        help=f"control period of the step grid [s] (default {DEFAULT_PERIOD:g})",
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument(
        "--no-consistency",
        action="store_true",
        help="leave out the parameter set's consistency findings",
    )
    parser.add_argument(
        "--list", action="store_true", help="list the maneuvers of the set and exit"
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            params = load_parameter_set(args.params)
        for warning in caught:
            print(f"warning: {warning.message}", file=sys.stderr)
        maneuver_set = (
            args.maneuver_set
            if args.maneuver_set is not None
            else default_maneuver_set(params.name)
        )
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", SampledProfileWarning)
            maneuvers = load_maneuver_set(maneuver_set)
        for warning in caught:  # a smoothing spline leaving its samples: one plain line each
            print(f"warning: {warning.message}", file=sys.stderr)
        if args.list:
            for name, maneuver in maneuvers.items():
                print(f"{name}: {maneuver.description or maneuver.command}")
            return EXIT_FEASIBLE
        if args.maneuver is None:
            parser.print_usage(sys.stderr)
            print("tirebench check: a maneuver name is required (or --list)", file=sys.stderr)
            return EXIT_USAGE
        if args.maneuver not in maneuvers:
            print(
                f"tirebench check: maneuver set {maneuver_set!r} has no maneuver "
                f"{args.maneuver!r}; "
                f"it has {', '.join(maneuvers)}",
                file=sys.stderr,
            )
            return EXIT_USAGE
        friction = (
            None
            if args.controller_friction is None
            else load_friction_preset(args.controller_friction)
        )
        # An overflow is not printed on its own (a numpy warning with its source line): the
        # model's own checks refuse the non-finite value it leads to, in one line (below).
        with np.errstate(over="ignore", invalid="ignore"):
            trajectory = maneuvers[args.maneuver].trajectory(params, friction)
            report = check_feasibility(
                trajectory, args.period, include_consistency=not args.no_consistency
            )
    except (ParameterError, ManeuverError, TrajectoryError) as error:
        print(f"tirebench check: {error}", file=sys.stderr)
        return EXIT_USAGE
    except UnicodeDecodeError as error:  # a binary file given as a parameter set or maneuver set
        print(
            f"tirebench check: {args.params if args.params else 'a file'} is not a text (UTF-8) "
            "YAML file "
            f"({error.reason} at byte {error.start}); give a parameter set name or a YAML file",
            file=sys.stderr,
        )
        return EXIT_USAGE
    except OSError as error:
        print(
            f"tirebench check: {error.filename or args.params}: {error.strerror or error}",
            file=sys.stderr,
        )
        return EXIT_USAGE
    except (ValueError, FloatingPointError) as error:
        # Values each inside their range can still be a bench the model cannot run (an
        # inertia of 1e308 kg m², an inductance of 1e-300 H): the model says why, in one line.
        print(
            f"tirebench check: the bench model cannot follow {args.maneuver!r} with parameter "
            f"set {args.params!r}: {' '.join(str(error).split())}",
            file=sys.stderr,
        )
        return EXIT_USAGE
    print(
        json.dumps(report.as_dict(), indent=2, ensure_ascii=False) if args.json else report.format()
    )
    return EXIT_FEASIBLE if report.feasible else EXIT_INFEASIBLE


if __name__ == "__main__":
    sys.exit(main())
