"""Benchmark of the bench model (issue 3): prints one JSON document.

* Cost of one 1 ms control period of the real-time (fixed-step) integrator,
  per friction model (the distributed one at N = 32 and 50), at the `bench`
  8 m/s cruise with a varying voltage, as CPU time and as a fraction of the
  period.  Goals: < 10 % for the lumped models, < 25 % for the distributed
  model at N = 50.  Each figure is the best of several blocks of periods
  (other processes on the machine only ever make a block slower).
* Offline real-time factor (simulated time / wall time) of a 10 s open-loop
  run with ``simulate`` (sampling and energy bookkeeping included), fixed-step
  and adaptive.

Run: PYTHONPATH=tirebench_plant python bench/bench_model.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
import warnings

from tirebench_model.friction import make_friction_model
from tirebench_model.operating_point import operating_point
from tirebench_model.parameters import ParameterWarning, load_friction_preset, load_parameter_set
from tirebench_model.simulation import InitialState, simulate_open_loop
from tirebench_model.simulator import BenchSimulator

PERIOD = 1e-3
CASES = {
    "lugre_lumped": ("cdw1999", {"model": "lugre_lumped"}, 0.10),
    "lugre_lumped_rolling": ("cdw1999", {"model": "lugre_lumped_rolling"}, 0.10),
    "lugre_distributed_N32": ("cdw1999", {"model": "lugre_distributed", "cell_count": 32}, 0.25),
    "lugre_distributed_N50": ("cdw1999", {"model": "lugre_distributed", "cell_count": 50}, 0.25),
    "burckhardt": ("burckhardt_dry_asphalt", {}, 0.10),
    "magic_formula": ("magic_formula_dry", {}, 0.10),
}


def _voltage(t: float, cruise: float) -> float:
    return cruise + 3.0 * math.sin(2.0 * math.pi * 0.5 * t)


def control_period_cost(params, model, blocks: int, periods: int) -> dict[str, float]:  # noqa: ANN001
    point = operating_point(params, 8.0, friction_model=model)
    sim = BenchSimulator(params, model)
    sim.reset(current=point.current, tire_speed=point.tire_speed, roller_speed=point.roller_speed)
    for k in range(200):  # warm-up
        sim.step(_voltage(k * PERIOD, point.voltage), PERIOD)
    best_cpu = best_wall = math.inf
    substeps = set()
    for block in range(blocks):
        cpu, wall = time.process_time(), time.perf_counter()
        for k in range(periods):
            sim.step(_voltage((block * periods + k) * PERIOD, point.voltage), PERIOD)
            substeps.add(sim.last_substep_count)
        best_cpu = min(best_cpu, (time.process_time() - cpu) / periods)
        best_wall = min(best_wall, (time.perf_counter() - wall) / periods)
    return {
        "cpu_per_period_us": best_cpu * 1e6,
        "wall_per_period_us": best_wall * 1e6,
        "fraction_of_period": best_cpu / PERIOD,
        "substeps_per_period": sorted(substeps),
    }


def real_time_factor(params, integrator: str, duration: float) -> dict[str, float]:  # noqa: ANN001
    point = operating_point(params, 8.0)
    initial = InitialState(point.current, point.tire_speed, point.roller_speed)
    wall = time.perf_counter()
    simulate_open_loop(
        params,
        lambda t: _voltage(t, point.voltage),
        duration,
        initial=initial,
        integrator=integrator,
    )
    elapsed = time.perf_counter() - wall
    return {"simulated_s": duration, "wall_s": elapsed, "real_time_factor": duration / elapsed}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    args = parser.parse_args()
    blocks, periods, duration = (2, 200, 1.0) if args.quick else (7, 1000, 10.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ParameterWarning)
        params = load_parameter_set("bench")
    results = {}
    for name, (preset, overrides, goal) in CASES.items():
        model = make_friction_model(params, load_friction_preset(preset, **overrides))
        cost = control_period_cost(params, model, blocks, periods)
        cost["goal_fraction"] = goal
        cost["meets_goal"] = cost["fraction_of_period"] < goal
        results[name] = cost
    report = {
        "benchmark": "tirebench_plant bench model",
        "parameter_set": params.name,
        "operating_point": "8 m/s cruise, voltage 7.2 V ± 3 V at 0.5 Hz",
        "control_period_s": PERIOD,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "fixed_step_control_period": results,
        "offline_10s_run": {
            "fixed_step": real_time_factor(params, "fixed_step", duration),
            "adaptive": real_time_factor(params, "adaptive", duration),
        },
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
