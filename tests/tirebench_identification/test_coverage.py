"""Honest uncertainty over noise seeds (issue 20): the 95 % intervals cover the truth, narrowly.

The distributed-LuGre bench of the shared fixtures (true σ0, σ1, μ_c, μ_s differ
from the nominal set) is simulated once: the traction sweep from 8 m/s, the slip
steps and the Stribeck run-ups (``stribeck_run_ups_from_2``, the procedure that
spans the slip velocities where g(s) shows: without it μ_c and μ_s − μ_c are
only determined to half-widths of ≈ 17 % and 30 %).  Its runs are measured
through the sensor chain with fine encoders and a torque-sensor μ (the chain
under which docs/identification.md §3 expects coverage; the default 4096-count
encoders bias σ1, errors in variables) and fitted from the nominal values.

The issue's criterion is over 20 seeds: the interval value ± 1.96·σ holds the
true value in at least 16, with half-width 1.96·σ/|truth| under 10 %, for every
free parameter and μ_s.  All 20 seeds take ≈ 80 s of fitting, so they run in
``bench/bench_friction_coverage.py`` (JSON); this test runs three of them and
asserts the same per-seed conditions (at most one miss in three per parameter,
every half-width under 10 %).
"""

from __future__ import annotations

from tirebench_identification.friction_fit import fit_friction
from tirebench_identification.friction_observation import observe_friction
from tirebench_identification.sensors import SensorChain, measure_run

FINE_SENSORS = dict(counts_per_revolution=65536, friction="measured", friction_noise=0.002)
#: The bench script's seeds 0…2 (its 20-seed study uses the same seed formula).
SEEDS = range(3)
Z95 = 1.959964


def test_the_stribeck_run_ups_trip_nothing_and_reach_the_widest_slips(stribeck_run, nominal):
    run, tripped = stribeck_run
    assert not tripped
    assert max(abs(run.current)) < nominal.current_limit
    # |s| beyond 1.1 m/s in traction and 0.3 m/s in braking (the sweep reaches ≈ 0.9 m/s)
    assert min(run.slip_velocity) < -1.1 and max(run.slip_velocity) > 0.3


def test_intervals_cover_the_truth_within_ten_percent(
    distributed_runs, stribeck_run, nominal, true_values
):
    truth = dict(true_values["lugre_distributed"])
    truth["static_excess"] = truth["static_friction"] - truth["coulomb_friction"]
    names = (
        "bristle_stiffness",
        "bristle_damping",
        "coulomb_friction",
        "static_excess",
        "static_friction",
    )
    runs = (distributed_runs["sweep"], distributed_runs["steps"], stribeck_run[0])
    hits = dict.fromkeys(names, 0)
    widest = dict.fromkeys(names, 0.0)
    for seed in SEEDS:
        observations = [
            observe_friction(
                measure_run(
                    run, nominal, SensorChain(seed=1000 + len(runs) * seed + k, **FINE_SENSORS)
                )
            )
            for k, run in enumerate(runs)
        ]
        fit = fit_friction(observations, nominal, nominal.friction)
        for name in names:
            estimate = fit.estimate(name)
            half_width = Z95 * estimate.standard_error
            hits[name] += abs(estimate.value - truth[name]) <= half_width
            widest[name] = max(widest[name], half_width / abs(truth[name]))
    assert all(count >= len(SEEDS) - 1 for count in hits.values()), hits
    assert all(width < 0.10 for width in widest.values()), widest
