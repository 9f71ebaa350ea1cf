"""Benchmark of the controllers (issue 5): prints one JSON document.

Compute time of one control step — ``controller.compute(measurement,
reference)`` — per controller type, in µs and as a percentage of a 1 ms
control period (goal: under 5 %).  The inputs are those of a real run: the
measured states and reference samples of a closed-loop run of the `bench`
ramp maneuver (4 → 8 m/s) with the ``lugre_distributed`` plant, replayed in
order, so the k_ω root finder sees the warm starts it sees in a run.  Each
figure is the best of several blocks (other processes on the machine only
ever make a block slower); process CPU time and wall time are both given.

Also reported: the cost of one evaluation of the controller's friction map
and its partials (the dominant part of the backstepping law), per map; and the
step of the backstepping law with each friction-state observer of docs/model.md
§5.1 (issue 19: distributed N = 50 and lumped with rolling, model copy and
output injection; goal: under 10 % of the period).

Run: PYTHONPATH=tirebench_plant:tirebench_trajectory:tirebench_control python
bench/bench_controller.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time

from tirebench_control.comparison import (
    RunSpec,
    controller_map,
    execute,
    parameter_set,
    reference_samples,
)
from tirebench_control.controller_factory import build_controller
from tirebench_control.map_access import scalar_map_partials
from tirebench_control.signals import REFERENCE_FIELDS, Measurement, ReferencePoint
from tirebench_model.kinematics import slip_velocity

PERIOD = 1e-3
GOAL_FRACTION = 0.05
CONTROLLERS = {
    "backstepping": ("backstepping", {}),
    "thesis_form": ("thesis_form", {}),
    "backstepping_k_omega_4": ("backstepping", {"roller_speed_gain": 4.0}),
    "pi": ("pi", {"control_period": PERIOD}),
}
MAPS = ("plant", "burckhardt_fit")
OBSERVER_GOAL_FRACTION = 0.10
#: name → (observer kind, observer friction overrides of the `bench` distributed model)
OBSERVERS = {
    "model_distributed_N50": ("model", {}),
    "injection_distributed_N50": ("injection", {}),
    "model_lumped_rolling": ("model", {"model": "lugre_lumped_rolling"}),
    "injection_lumped_rolling": ("injection", {"model": "lugre_lumped_rolling"}),
}


def recorded_inputs(samples: int) -> tuple[list[Measurement], list[ReferencePoint], str]:
    """(measurements, references) along a closed-loop ramp run with the dynamic plant."""
    spec = RunSpec("ramp", duration=samples * PERIOD)
    result = execute(spec)
    ref = reference_samples("bench", "", "ramp", "plant", PERIOD)
    s = result.series
    measurements = [
        Measurement(
            float(s["tire_speed"][k]),
            float(s["roller_speed"][k]),
            float(s["current"][k]),
            float(s["time"][k]),
        )
        for k in range(s["time"].size)
    ]
    columns = {name: getattr(ref, name).tolist() for name in REFERENCE_FIELDS}
    references = [
        ReferencePoint(*(columns[name][k] for name in REFERENCE_FIELDS))
        for k in range(s["time"].size)
    ]
    return measurements, references, spec.describe()


def step_cost(
    controller, measurements, references, blocks: int, goal: float = GOAL_FRACTION
) -> dict[str, float]:  # noqa: ANN001
    best_cpu = best_wall = math.inf
    pairs = list(zip(measurements, references, strict=True))
    for _ in range(blocks):
        controller.reset()
        cpu, wall = time.process_time(), time.perf_counter()
        for measurement, reference in pairs:
            controller.compute(measurement, reference)
        best_cpu = min(best_cpu, (time.process_time() - cpu) / len(pairs))
        best_wall = min(best_wall, (time.perf_counter() - wall) / len(pairs))
    return {
        "cpu_per_step_us": best_cpu * 1e6,
        "wall_per_step_us": best_wall * 1e6,
        "percent_of_1ms_period": 100.0 * best_cpu / PERIOD,
        "meets_goal": best_cpu / PERIOD < goal,
    }


def map_cost(friction_map, measurements, params, blocks: int) -> float:  # noqa: ANN001
    evaluate = scalar_map_partials(friction_map)
    points = [
        (
            slip_velocity(m.tire_speed, m.roller_speed, params.tire_radius, params.roller_radius),
            m.roller_speed,
        )
        for m in measurements
    ]
    best = math.inf
    for _ in range(blocks):
        cpu = time.process_time()
        for s, w2 in points:
            evaluate(s, w2)
        best = min(best, (time.process_time() - cpu) / len(points))
    return best * 1e6


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true", help="fewer samples and repetitions (a smoke run)"
    )
    args = parser.parse_args(argv)
    samples, blocks = (500, 2) if args.quick else (5000, 5)
    params = parameter_set("bench")
    measurements, references, source = recorded_inputs(samples)
    results: dict[str, dict[str, dict[str, float]]] = {}
    for map_kind in MAPS:
        mu_hat = controller_map("bench", map_kind)
        results[map_kind] = {
            name: step_cost(
                build_controller(kind, params, mu_hat, gains), measurements, references, blocks
            )
            for name, (kind, gains) in CONTROLLERS.items()
        }
        results[map_kind]["map_and_partials_us"] = map_cost(mu_hat, measurements, params, blocks)  # type: ignore[assignment]
    from tirebench_control.controller_factory import friction_model_variant
    from tirebench_control.friction_observer import ObserverSettings

    observers = {}
    for name, (kind, overrides) in OBSERVERS.items():
        model = friction_model_variant(params, params.friction, overrides)
        controller = build_controller(
            "backstepping",
            params,
            controller_map("bench", "plant"),
            {},
            ObserverSettings(kind, injection_gain=10.0),
            model,
        )
        observers[name] = step_cost(
            controller, measurements, references, blocks, OBSERVER_GOAL_FRACTION
        )
    report = {
        "benchmark": "tirebench_control controller step",
        "parameter_set": params.name,
        "motor_note": "bench keeps K_f != K_m (non-conservative motor model); irrelevant to "
        "compute time",
        "inputs": f"{len(measurements)} recorded samples of {source}",
        "control_period_s": PERIOD,
        "goal_percent_of_period": 100.0 * GOAL_FRACTION,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "per_controller_map": results,
        "observer_goal_percent_of_period": 100.0 * OBSERVER_GOAL_FRACTION,
        "backstepping_with_observer": observers,
    }
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
