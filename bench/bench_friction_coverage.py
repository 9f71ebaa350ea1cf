"""The 20-seed coverage study of the dynamic friction fit (issue 20): prints one JSON document.

The criterion (issue 20, "done when"): on simulated runs with sensor noise,
over 20 seeds, the 95 % interval value ± 1.96·σ of every fitted parameter
holds the true value in at least 16 of them, with a half-width under 10 %
*of the true value* (1.96·σ/|truth|, the definition
tests/tirebench_identification/test_coverage.py checks on a few seeds).

The bench is the shared fixtures' true distributed-LuGre bench
(:data:`tirebench_identification.simulated_study.TRUE_FRICTION`: σ0 = 46,
σ1 = 4.0, μ_c = 0.55, μ_s = 0.97, so μ_s − μ_c = 0.42), the controller and the
trajectory on the nominal `bench` set; each procedure is simulated once,
noise-free, with the plant node's default safety trips (a run that trips is
reported), then measured through the fine sensor chain (65536-count
encoders, torque-sensor μ with 0.002 RMS noise, 5 mA current noise) with
each seed and fitted from the nominal values (`tirebench fit`'s fit).

Two procedure sets are run in the same process, so their figures compare:
``before`` — the traction sweep from 8 m/s and the slip steps (the runs the
coverage test used); ``after`` — the same plus ``stribeck_run_ups_from_2``,
which puts the friction near its largest reachable stress over the widest
span of slip velocity the bench reaches (its description says how).

Per parameter: hits (intervals holding the truth), the widest and the median
half-width in % of the true value, the largest |error|/σ and the mean signed
error/σ (a bias).  Per procedure: the
feasibility check's tightest margin, whether a default trip fired, the peak
current, the |s| range, and how far the simulated μ is from the steady state
μ_ss(s, ω2) (quasi-static or not).

Run: source tools/env.sh && python bench/bench_friction_coverage.py [--seeds 20]
[--sets before,after] (about 90 s of CPU for both sets at 20 seeds).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time

import numpy as np

from tirebench_identification.friction_fit import fit_friction
from tirebench_identification.friction_observation import observe_friction
from tirebench_identification.procedures import identification_procedures
from tirebench_identification.sensors import SensorChain, measure_run
from tirebench_identification.simulated_runs import bench_supervisor, simulate_maneuver
from tirebench_identification.simulated_study import TRUE_FRICTION
from tirebench_model.friction import make_friction_model
from tirebench_model.parameters import load_friction_preset, load_parameter_set
from tirebench_trajectory.feasibility import check_feasibility

FINE_SENSORS = dict(counts_per_revolution=65536, friction="measured", friction_noise=0.002)
Z95 = 1.959964
SETS = {
    "before": ("sweep_traction_from_8", "slip_steps_and_reversals"),
    "after": ("sweep_traction_from_8", "slip_steps_and_reversals", "stribeck_run_ups_from_2"),
}
PARAMETERS = (
    "bristle_stiffness",
    "bristle_damping",
    "coulomb_friction",
    "static_excess",
    "static_friction",
)


def _procedure_figures(run, truth_bench, margin: float, tripped: bool) -> dict[str, object]:
    model = make_friction_model(truth_bench)
    steady = np.asarray(model.steady_map(run.slip_velocity, run.roller_speed), dtype=float)
    lag = np.abs(run.friction_coefficient - steady)
    # The loaded phases (|μ_ss| > 0.2, where μ_ss carries g(s)), and of those the quasi-static
    # ones by the static fits' rule (quasi_static.py: |dλ/dt| ≤ 0.03 1/s).
    loaded = np.abs(steady) > 0.2
    still = loaded & (np.abs(np.gradient(run.slip_ratio, run.time)) <= 0.03)
    return {
        "feasibility_tightest_margin": round(margin, 4),
        "tripped": tripped,
        "peak_current_A": round(float(np.max(np.abs(run.current))), 3),
        "abs_slip_range_m_per_s_where_abs_mu_ss_gt_0.2": [
            round(float(np.min(np.abs(run.slip_velocity[loaded]))), 3),
            round(float(np.max(np.abs(run.slip_velocity[loaded]))), 3),
        ],
        "seconds_with_abs_mu_ss_gt_0.2": round(float(np.mean(loaded) * run.time[-1]), 2),
        "abs_mu_minus_steady_state_where_abs_mu_ss_gt_0.2": {
            "max": round(float(np.max(lag[loaded])), 4),
            "rms": round(float(np.sqrt(np.mean(lag[loaded] ** 2))), 4),
        },
        "abs_mu_minus_steady_state_there_with_abs_dlambda_dt_le_0.03": {
            "seconds": round(float(np.mean(still) * run.time[-1]), 2),
            "max": round(float(np.max(lag[still])), 4) if still.any() else None,
            "rms": round(float(np.sqrt(np.mean(lag[still] ** 2))), 4) if still.any() else None,
        },
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--sets", default="before,after", help=f"comma list of {sorted(SETS)}")
    args = parser.parse_args()
    chosen = [name.strip() for name in args.sets.split(",") if name.strip()]
    unknown = sorted(set(chosen) - set(SETS))
    if unknown:
        parser.error(f"unknown set(s) {unknown}; allowed: {sorted(SETS)}")
    nominal = load_parameter_set("bench")
    truth_bench = nominal.with_friction(load_friction_preset("cdw1999", **TRUE_FRICTION))
    truth = dict(TRUE_FRICTION)
    truth["static_excess"] = truth["static_friction"] - truth["coulomb_friction"]
    procedures = identification_procedures()
    started = time.perf_counter()
    runs, figures = {}, {}
    for name in sorted({run for set_name in chosen for run in SETS[set_name]}):
        maneuver = procedures[name]
        report = check_feasibility(maneuver.trajectory(nominal))
        supervisor = bench_supervisor(truth_bench)
        runs[name] = simulate_maneuver(
            truth_bench, maneuver, nominal=nominal, supervisor=supervisor
        )
        figures[name] = _procedure_figures(
            runs[name], truth_bench, report.tightest_margin, supervisor.tripped
        )
    simulated = time.perf_counter() - started
    results: dict[str, object] = {}
    for set_name in chosen:
        names = SETS[set_name]
        half_widths: dict[str, list[float]] = {p: [] for p in PARAMETERS}
        hits = dict.fromkeys(PARAMETERS, 0)
        worst = dict.fromkeys(PARAMETERS, 0.0)
        signed: dict[str, list[float]] = {p: [] for p in PARAMETERS}
        fit_started = time.perf_counter()
        for seed in range(args.seeds):
            observations = [
                observe_friction(
                    measure_run(
                        runs[name],
                        nominal,
                        SensorChain(seed=1000 + len(names) * seed + k, **FINE_SENSORS),
                    )
                )
                for k, name in enumerate(names)
            ]
            fit = fit_friction(observations, nominal, nominal.friction)
            for parameter in PARAMETERS:
                estimate = fit.estimate(parameter)
                half_width = Z95 * estimate.standard_error
                hits[parameter] += abs(estimate.value - truth[parameter]) <= half_width
                half_widths[parameter].append(100.0 * half_width / abs(truth[parameter]))
                error = (estimate.value - truth[parameter]) / estimate.standard_error
                worst[parameter] = max(worst[parameter], abs(error))
                signed[parameter].append(error)
        results[set_name] = {
            "procedures": list(names),
            "fit_seconds_per_seed": round((time.perf_counter() - fit_started) / args.seeds, 2),
            "parameters": {
                parameter: {
                    "true_value": truth[parameter],
                    "hits": f"{hits[parameter]}/{args.seeds}",
                    "widest_half_width_pct": round(max(half_widths[parameter]), 2),
                    "median_half_width_pct": round(statistics.median(half_widths[parameter]), 2),
                    "largest_error_in_sigmas": round(worst[parameter], 2),
                    # a bias shows as a mean error away from 0 (± ~0.22 for 20 seeds without one)
                    "mean_error_in_sigmas": round(statistics.fmean(signed[parameter]), 2),
                    "meets_issue_20": hits[parameter] >= 0.8 * args.seeds
                    and max(half_widths[parameter]) < 10.0,
                }
                for parameter in PARAMETERS
            },
        }
    print(
        json.dumps(
            {
                "benchmark": "friction fit coverage over noise seeds (issue 20)",
                "seeds": args.seeds,
                "sensors": FINE_SENSORS,
                "half_width_definition": "1.96*standard_error / |true value|, in %",
                "simulation_seconds": round(simulated, 1),
                "procedures": figures,
                "sets": results,
                "cpu_count": os.cpu_count(),
                "load_average": [round(x, 2) for x in os.getloadavg()],
                "python": platform.python_version(),
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
