"""Command line of the bench model: offline open-loop runs, consistency reports, parameter sets.

    simulate      run the bench open loop for a voltage profile, print a summary, save CSV
    consistency   the §4/§7 consistency report of a parameter set
    parameter-sets  list the shipped parameter sets and friction presets

Each entry point is ``main(argv) -> int`` (0 on success, 2 on bad input).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .cli_flags import add_params_option
from .consistency import consistency_report
from .friction import make_friction_model, registry
from .operating_point import operating_point
from .parameters import (
    BenchParameters,
    ParameterError,
    ParameterWarning,
    available_friction_presets,
    available_parameter_sets,
    load_friction_preset,
    load_parameter_set,
)
from .simulation import InitialState, simulate_open_loop


def _parameters(args: argparse.Namespace) -> BenchParameters:
    params = load_parameter_set(args.params)
    if args.friction or args.friction_model:
        overrides = {"model": args.friction_model} if args.friction_model else {}
        preset = args.friction or params.friction.preset
        if preset:
            params = params.with_friction(load_friction_preset(preset, **overrides))
        else:
            raise ParameterError(
                ["--friction-model needs a preset (--friction) when the set has none"]
            )
    return params


def _voltage_profile(args: argparse.Namespace) -> Callable[[float], float] | float:
    if args.voltage_csv:
        times, volts = _read_voltage_csv(Path(args.voltage_csv))

        def held(t: float) -> float:
            index = int(np.searchsorted(times, t, side="right")) - 1
            return float(volts[max(index, 0)])

        return held
    if args.sine:
        offset, amplitude, frequency = args.sine
        return lambda t: offset + amplitude * math.sin(2.0 * math.pi * frequency * t)
    return float(args.voltage)


def _read_voltage_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``time, voltage`` (a header row is skipped); held between rows."""
    if not path.is_file():
        raise ValueError(f"voltage CSV {path} does not exist")
    rows = []
    with path.open(newline="", encoding="utf-8") as handle:
        for number, row in enumerate(csv.reader(handle), start=1):
            if not row or row[0].strip().startswith("#"):
                continue
            try:
                rows.append((float(row[0]), float(row[1])))
            except (ValueError, IndexError):
                if rows or number > 1:
                    raise ValueError(
                        f"{path}:{number}: expected 'time, voltage' numbers, got {row!r}"
                    ) from None
    if not rows:
        raise ValueError(f"{path}: no 'time, voltage' rows")
    data = np.array(rows)
    if np.any(np.diff(data[:, 0]) <= 0.0):
        raise ValueError(f"{path}: times must increase strictly")
    return data[:, 0], data[:, 1]


def _simulate(args: argparse.Namespace) -> int:
    params = _parameters(args)
    model = make_friction_model(params)
    if args.speed is not None:
        point = operating_point(params, args.speed, friction_model=model)
        if not point.friction_feasible:
            raise ValueError(
                f"cannot start in steady rolling at {args.speed} m/s: friction needs |μ| = "
                f"{abs(point.friction_coefficient):.4g} > peak "
                f"{abs(point.friction_peak.friction_coefficient):.4g}"
            )
        initial = InitialState(point.current, point.tire_speed, point.roller_speed)
    else:
        initial = InitialState()
    result = simulate_open_loop(
        params,
        _voltage_profile(args),
        args.duration,
        control_period=args.period,
        initial=initial,
        friction_model=model,
        stateless_friction=args.stateless,
        integrator=args.integrator,
        brake_torque=args.brake_torque,
    )
    print(result.summary())
    if args.csv:
        print(f"wrote {result.to_csv(args.csv)}")
    return 0


def _consistency(args: argparse.Namespace) -> int:
    report = consistency_report(
        _parameters(args), reference_speed=args.speed, reference_acceleration=args.acceleration
    )
    print(report.format())
    return 0


def _list(_args: argparse.Namespace) -> int:
    print("parameter sets: " + ", ".join(available_parameter_sets()))
    print("friction presets: " + ", ".join(available_friction_presets()))
    print("friction models: " + ", ".join(registry.model_names()))
    return 0


def build_parser(prog: str = "tirebench") -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog, description="Tire–roller bench model: offline runs and checks."
    )
    commands = parser.add_subparsers(dest="command", required=True)

    def parameter_options(sub: argparse.ArgumentParser) -> None:
        add_params_option(
            sub,
            help="parameter set name or YAML path (default: bench)",
            deprecated=("--parameters", "-p"),
        )
        sub.add_argument(
            "--friction",
            help="friction preset replacing the set's (e.g. cdw2003, burckhardt_dry_asphalt)",
        )
        sub.add_argument(
            "--friction-model", choices=registry.model_names(), help="friction model for the preset"
        )

    sim = commands.add_parser("simulate", help="run the bench open loop for a voltage profile")
    parameter_options(sim)
    profile = sim.add_mutually_exclusive_group()
    profile.add_argument("--voltage", type=float, default=0.0, help="constant voltage command [V]")
    profile.add_argument(
        "--sine",
        type=float,
        nargs=3,
        metavar=("OFFSET", "AMPLITUDE", "FREQUENCY"),
        help="V(t) = offset + amplitude·sin(2π·f·t)",
    )
    profile.add_argument(
        "--voltage-csv", help="CSV of 'time, voltage' rows, each held until the next"
    )
    sim.add_argument("--duration", type=float, default=10.0, help="run length [s] (default 10)")
    sim.add_argument("--period", type=float, default=1e-3, help="control period [s] (default 1e-3)")
    sim.add_argument(
        "--speed",
        type=float,
        help="start in steady rolling at this roller surface speed [m/s] (default: at rest)",
    )
    sim.add_argument("--integrator", choices=("fixed_step", "adaptive"), default="fixed_step")
    sim.add_argument(
        "--stateless",
        action="store_true",
        help="use the friction model's steady-state map (no friction state)",
    )
    sim.add_argument(
        "--brake-torque", type=float, default=0.0, help="constant roller brake torque [N·m]"
    )
    sim.add_argument("--csv", help="write the time series to this CSV file")
    sim.set_defaults(handler=_simulate)

    check = commands.add_parser(
        "consistency", help="consistency report of a parameter set (docs/model.md §4, §7)"
    )
    parameter_options(check)
    check.add_argument(
        "--speed", type=float, default=8.0, help="reference cruise speed [m/s] (default 8)"
    )
    check.add_argument(
        "--acceleration",
        type=float,
        default=1.0,
        help="acceleration for the speed limit [m/s²] (default 1)",
    )
    check.set_defaults(handler=_consistency)

    listing = commands.add_parser(
        "parameter-sets", help="list parameter sets, friction presets and models"
    )
    listing.set_defaults(handler=_list)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ParameterWarning)
        try:
            status = int(args.handler(args))  # argparse's handler: an exit status
        except (ParameterError, ValueError, FloatingPointError) as error:
            status = 2
            failure: Exception | None = error
        else:
            failure = None
    for warning in caught:
        if issubclass(warning.category, ParameterWarning):
            print(f"warning: {warning.message}", file=sys.stderr)
    if failure is not None:
        print(f"error: {failure}", file=sys.stderr)
    return status


if __name__ == "__main__":
    raise SystemExit(main())
