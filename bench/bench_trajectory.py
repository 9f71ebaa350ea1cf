"""Benchmark of the trajectory generator (issue 4): prints one JSON document.

* Offline sampling: build each shipped ``bench`` maneuver and evaluate it on
  the 1 ms step grid in one vectorised call (what the offline closed loop
  does with ``trajectory.sample_steps(T)``); reported as CPU time and as a
  real-time factor (maneuver duration / CPU time).  Goal: ≥ 10 for the speed
  maneuvers (a 10 s maneuver sampled in under 1 s).
* Node-style evaluation: the cost per step of evaluating one step at a time
  and blocks of 10, 100 and 1000 steps, as a fraction of the 1 ms period.
  One step at a time is dominated by fixed overhead (the vectorised root
  finder's setup, the map's numpy calls); a node must evaluate its lookahead
  in blocks — block and one-by-one results are bit-identical (tested).
  Goal: < 25 % of the period per step in blocks of 100.
* Feasibility check (with the parameter set's consistency report) per preset.

Each figure is the best of a few repetitions (other processes on the machine
only ever make a repetition slower).

Run: PYTHONPATH=tirebench_plant:tirebench_trajectory python bench/bench_trajectory.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
import warnings
from collections.abc import Callable

from tirebench_model.parameters import load_parameter_set
from tirebench_trajectory.feasibility import check_feasibility
from tirebench_trajectory.maneuver_presets import load_maneuver_set

PERIOD = 1e-3
SAMPLING_GOAL = 10.0
BLOCK_GOAL = 0.25


def best_cpu_time(action: Callable[[], object], repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.process_time()
        action()
        best = min(best, time.process_time() - start)
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one repetition, fewer blocks")
    args = parser.parse_args()
    repeats = 1 if args.quick else 3
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        params = load_parameter_set("bench")
    maneuvers = load_maneuver_set("bench")

    sampling: dict[str, dict[str, float]] = {}
    for name, maneuver in maneuvers.items():
        build = best_cpu_time(lambda: maneuver.trajectory(params), repeats)  # noqa: B023 (called in this iteration)
        # A fresh trajectory each time: its peak table is built lazily on first use.
        full = best_cpu_time(lambda: maneuver.trajectory(params).sample_steps(PERIOD), repeats)  # noqa: B023 (called in this iteration)
        sampling[name] = {
            "command": maneuver.command,
            "duration_s": maneuver.duration,
            "build_cpu_s": build,
            "build_and_sample_cpu_s": full,
            "real_time_factor": maneuver.duration / full,
        }

    ramp = maneuvers["ramp"].trajectory(params)
    ramp.sample_steps(PERIOD)  # peak table built
    blocks: dict[str, float] = {}
    for size in (1, 10, 100, 1000):
        count = max(1, (20 if args.quick else 100) // size) if size < 1000 else 2
        first = 900  # the first corner blend and the ramp

        def run(size: int = size, count: int = count) -> None:
            for b in range(count):
                ramp.sample_steps(PERIOD, first + b * size, size)  # noqa: B023 (called in this iteration)

        blocks[f"block_{size}"] = best_cpu_time(run, repeats) / (count * size) / PERIOD

    feasibility = {
        name: best_cpu_time(lambda m=maneuver: check_feasibility(m.trajectory(params)), 1)
        for name, maneuver in maneuvers.items()
    }

    speed_factors = [v["real_time_factor"] for v in sampling.values() if v["command"] == "speed"]
    report = {
        "machine": {
            "python": platform.python_version(),
            "processor": platform.processor() or platform.machine(),
        },
        "parameter_set": params.name,
        "friction_model": params.friction.model,
        "note": "bench keeps the thesis's K_f != K_m: its motor model is not energy-conserving",
        "offline_sampling_1ms_grid": sampling,
        "per_step_cost_fraction_of_period": blocks,
        "feasibility_check_cpu_s": feasibility,
        "goals": {
            "speed_maneuver_real_time_factor_min": SAMPLING_GOAL,
            "speed_maneuver_real_time_factor_met": min(speed_factors) >= SAMPLING_GOAL,
            "block_100_fraction_max": BLOCK_GOAL,
            "block_100_fraction_met": blocks["block_100"] < BLOCK_GOAL,
        },
    }
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
