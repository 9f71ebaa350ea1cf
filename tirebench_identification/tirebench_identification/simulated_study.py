"""A set of simulated bags of every procedure, for trying the tools without a bench (and for the
docs' numbers).

    tirebench simulate-procedures OUT [--sensors default|fine|none] [--seed N] [--procedures ...]

(also ``python -m tirebench_identification.simulated_study``)

writes into OUT one bag per identification procedure (procedures/identification.yaml)
and per calibration procedure (procedures/calibration.yaml, the `bench` motor's
variants), recorded on a simulated bench whose friction and motor/roller differ
from the nominal `bench` set (the values below), through the chosen sensors:

- ``default``: the hardware driver's defaults (4096-count encoders, Kalman speed
  estimator, μ estimated from the roller, 5 mA current noise);
- ``fine``: 65536-count encoders and a torque-sensor μ (0.002 RMS noise);
- ``none``: the exact simulated states and μ.

The bags record the nominal set in their run metadata, as the nodes would: the
truth is written separately to ``OUT/truth.yaml`` (a parameter file), so a fit can
be checked against it.  **These are simulated data.**
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import TypedDict

from tirebench_model.parameters import BenchParameters, load_friction_preset, load_parameter_set

from .bag_export import write_run_bag
from .parameter_set_writer import write_parameter_file
from .procedures import calibration_procedures, identification_procedures
from .sensors import SensorChain, measure_run
from .simulated_runs import simulate_maneuver, simulate_procedure

# : The simulated bench's friction (cdw1999 with other σ0, σ1, μ_c, μ_s) and motor/roller (nominal:
# bench).
TRUE_FRICTION = dict(
    bristle_stiffness=46.0, bristle_damping=4.0, coulomb_friction=0.55, static_friction=0.97
)


class _BenchValues(TypedDict):
    """The bench values :data:`TRUE_BENCH` changes (all floats, BenchParameters' fields)."""

    armature_resistance: float
    armature_inductance: float
    torque_constant: float
    back_emf_constant: float
    tire_viscous_friction: float
    roller_inertia: float
    load_coefficient: float
    roller_viscous_friction: float


TRUE_BENCH = _BenchValues(
    armature_resistance=10.2,
    armature_inductance=0.018,
    torque_constant=0.95,
    back_emf_constant=1.5e-4,
    tire_viscous_friction=1e-4,
    roller_inertia=0.40,
    load_coefficient=0.10,
    roller_viscous_friction=0.002,
)
SENSOR_CHOICES = {
    "default": dict(),
    "fine": dict(counts_per_revolution=65536, friction="measured", friction_noise=0.002),
    "none": None,
}


def true_bench(nominal: BenchParameters) -> BenchParameters:
    """The simulated bench: the nominal set with :data:`TRUE_BENCH` and :data:`TRUE_FRICTION`."""
    return dataclasses.replace(
        nominal,
        name=f"{nominal.name}_simulated_truth",
        **TRUE_BENCH,
        friction=dataclasses.replace(load_friction_preset("cdw1999", **TRUE_FRICTION), preset=""),
    )


def write_study(
    directory: str | Path,
    sensors: str = "default",
    seed: int = 0,
    procedures: list[str] | None = None,
) -> list[Path]:
    """Simulate and write the bags (module docstring); returns their paths."""
    if sensors not in SENSOR_CHOICES:
        raise ValueError(f"sensors must be one of {', '.join(SENSOR_CHOICES)}, got {sensors!r}")
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    nominal = load_parameter_set("bench")
    truth = true_bench(nominal)
    write_parameter_file(
        truth, out / "truth.yaml", "The simulated bench's true parameters (not in the bags)."
    )
    runs = [
        simulate_maneuver(truth, maneuver, nominal=nominal)
        for name, maneuver in identification_procedures().items()
        if procedures is None or name in procedures
    ]
    runs += [
        simulate_procedure(truth, procedure, nominal=nominal)
        for name, procedure in calibration_procedures().items()
        if not name.endswith("_24v") and (procedures is None or name in procedures)
    ]
    paths = []
    for k, run in enumerate(runs):
        choice = SENSOR_CHOICES[sensors]
        recorded = (
            run
            if choice is None
            # SENSOR_CHOICES holds SensorChain keyword arguments (a table of named options).
            else measure_run(run, nominal, SensorChain(seed=seed + k, **choice))  # type: ignore[arg-type]
        )
        paths.append(write_run_bag(recorded, out / run.procedure))
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="tirebench simulate-procedures",
        description=__doc__.split("\n\n")[0],
    )
    parser.add_argument("out", help="directory for the bags (created)")
    parser.add_argument(
        "--sensors",
        default="default",
        choices=list(SENSOR_CHOICES),
        help="the sensor chain the bags are measured through (default: the driver's defaults)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    parser.add_argument(
        "--procedures",
        nargs="+",
        metavar="NAME",
        help="only these procedures (default: every identification and calibration procedure)",
    )
    args = parser.parse_args(argv)
    known = [*identification_procedures(), *calibration_procedures()]
    unknown = [name for name in args.procedures or () if name not in known]
    if unknown:
        parser.error(f"unknown procedure {', '.join(unknown)}; one of: {', '.join(known)}")
    for path in write_study(args.out, args.sensors, args.seed, args.procedures):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
