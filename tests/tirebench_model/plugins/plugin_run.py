"""Run one friction plugin through the bench in a process of its own; print what it saw as JSON.

Usage: python plugin_run.py kiencke_map|relaxed_magic_formula

The plugin registers itself when imported, into this process's friction
registry only (so the test session's registry keeps the shipped models).
Then the bench meets it through every place that asks the registry: the
loader (a parameter set with the plugin round-trips), the perturbed bench
(:mod:`tirebench_model.parameter_perturbation`), the plant's integrator (the
state's rates), a closed loop (trajectory, backstepping controller, plant),
the friction-state observer and identification's replay.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import sys

import numpy as np

from tirebench_control.closed_loop import initial_state_with_errors, run_closed_loop
from tirebench_control.controller_factory import build_controller
from tirebench_control.friction_observer import FrictionStateObserver, ObserverSettings
from tirebench_control.gains import GainError
from tirebench_identification.friction_replay import ContactMotion, replay_friction
from tirebench_model.dynamics import BenchDynamics
from tirebench_model.friction import make_friction_model, registry
from tirebench_model.parameter_perturbation import describe_difference, perturb
from tirebench_model.parameters import (
    BenchParameters,
    FrictionParameters,
    load_parameter_set,
    parameters_from_mapping,
    parameters_to_mapping,
)
from tirebench_model.simulator import BenchSimulator
from tirebench_trajectory.maneuver_presets import load_maneuver

#: The plugins and the record each runs with (Kiencke: μ_p = 1 at λ_p = 0.15; the relaxed
#: Magic Formula: the dry-road coefficients of docs/model.md §7 and a 5 mm relaxation length,
#: short enough that its rate R1|ω1|/L_r ≈ 1600 1/s at 8 m/s outruns the electrical R/L).
VALUES: dict[str, dict[str, float]] = {
    "kiencke_map": {"peak_friction": 1.0, "peak_slip_ratio": 0.15},
    "relaxed_magic_formula": {
        "stiffness_factor": 10.0,
        "shape_factor": 1.9,
        "peak_factor": 1.0,
        "curvature_factor": 0.97,
        "relaxation_length": 0.005,
    },
}
PERIOD = 1e-3  # [s] the bench's control period
STEPS = 400  # 0.4 s of the `constant` maneuver
SLIP_ERROR, CURRENT_ERROR = 0.05, 0.1  # s̃(0) [m/s], z̃(0) [A]


def _bench(plugin: str) -> tuple[BenchParameters, str, tuple[str, ...]]:
    module = importlib.import_module(plugin)  # registers the plugin's family
    family = registry.family_of(module.MODEL)
    record = family.record(**VALUES[plugin])
    bench = load_parameter_set("bench").with_friction(FrictionParameters(module.MODEL, "", record))
    return bench, module.MODEL, family.field_names


def _perturbation(bench: BenchParameters, fields: tuple[str, ...]) -> dict[str, object]:
    perturbed = perturb(bench, 0.05, 11)
    ratios = {
        name: getattr(perturbed.friction.values, name) / getattr(bench.friction.values, name)
        for name in fields
    }
    return {
        "declared": list(registry.family_of(bench.friction.model).perturbation.keys),
        "ratios": ratios,
        "description": describe_difference(bench, perturbed),
    }


def _closed_loop(bench: BenchParameters) -> dict[str, object]:
    """The `constant` maneuver from a start off the reference by s̃(0) and z̃(0)."""
    model = make_friction_model(bench)
    reference = load_maneuver("constant", bench).trajectory(bench, model).sample_steps(PERIOD)
    controller = build_controller("backstepping", bench, model)
    start = initial_state_with_errors(
        reference, bench, controller, slip_error=SLIP_ERROR, current_error=CURRENT_ERROR
    )
    result = run_closed_loop(
        bench, reference, controller, control_period=PERIOD, initial=start, steps=STEPS
    )
    slip_error = np.abs(result.series["slip_velocity_error"])
    plant = ("current", "tire_speed", "roller_speed", "slip_velocity", "friction_coefficient")
    return {
        "plant_friction": result.plant_friction,
        "samples": int(result.series["time"].size),
        "finite": bool(all(np.all(np.isfinite(result.series[name])) for name in plant)),
        "slip_error_start": float(slip_error[0]),
        "slip_error_end": float(slip_error[-1]),
        "friction_span": float(np.ptp(result.series["friction_coefficient"])),
    }


def _integration(bench: BenchParameters) -> dict[str, object]:
    """What the plant's integrator takes of the state at the 8 m/s cruise of `constant`."""
    model = make_friction_model(bench)
    tire_speed, roller_speed = 7.9 / bench.tire_radius, 8.0 / bench.roller_radius
    slip = 8.0 - 7.9
    stiffness = model.state_stiffness(slip, tire_speed)
    simulator = BenchSimulator(bench)
    simulator.reset(current=1.0, tire_speed=tire_speed, roller_speed=roller_speed)
    return {
        "state_size": BenchDynamics(bench).state_size,
        "relaxation": None if stiffness is None else stiffness.relaxation,
        "electrical_rate": bench.armature_resistance / bench.armature_inductance,
        "fastest_rate": simulator.dynamics.stiffness_rates(tire_speed, roller_speed)[0],
        "substeps_per_period": simulator.substep_count(PERIOD),
    }


def _observer_and_replay(bench: BenchParameters) -> dict[str, object]:
    model = make_friction_model(bench)
    observer_error = ""
    try:
        FrictionStateObserver(bench, model, ObserverSettings("model"))
    except GainError as error:
        observer_error = str(error)
    time = np.linspace(0.0, 0.1, 101)
    motion = ContactMotion(
        time,
        np.full(101, 0.1),
        np.full(101, 7.9 / bench.tire_radius),
        np.full(101, 8.0 / bench.roller_radius),
    )
    replay: dict[str, object]
    try:
        mu = replay_friction(model, motion)
        steady = np.asarray(model.steady_map(motion.slip_velocity, motion.roller_speed))
        replay = {"replayed": True, "equals_steady_map": bool(np.array_equal(mu, steady))}
    except ValueError as error:
        replay = {"replayed": False, "error": str(error)}
    return {"observer_error": observer_error, "replay": replay}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("plugin", choices=sorted(VALUES))
    plugin = parser.parse_args().plugin
    bench, model, fields = _bench(plugin)
    report = {
        "model": model,
        "registered": model in registry.model_names(),
        "dynamic_models": list(registry.dynamic_models()),
        "round_trip": parameters_from_mapping(parameters_to_mapping(bench)) == bench,
        "record_fields": list(fields),
        "record_type": type(bench.friction.values).__name__,
        "record_is_dataclass": dataclasses.is_dataclass(bench.friction.values),
        "perturbation": _perturbation(bench, fields),
        "integration": _integration(bench),
        "closed_loop": _closed_loop(bench),
        **_observer_and_replay(bench),
    }
    json.dump(report, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
