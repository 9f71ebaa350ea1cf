"""Honest uncertainty over many noise seeds (issue 20): the 95 % intervals cover the truth.

The distributed-LuGre bench of the shared fixtures (true σ0, σ1, μ_c, μ_s differ
from the nominal set) is simulated once (a traction sweep and the slip steps);
its runs are measured through the sensor chain with fine encoders and a
torque-sensor μ (the chain under which docs/identification.md §3 expects
coverage; the default 4096-count encoders bias σ1, errors in variables) with 20
noise seeds, and each is fitted from the nominal values.  Over the 20 fits the
interval value ± 1.96·σ must hold the true value at least 16 times for every
free parameter and for μ_s.  Half-widths under 10 % hold for σ0, σ1 and μ_s;
the split of μ_s into μ_c and μ_s − μ_c is much less determined by these two
runs (half-widths ≈ 17 % and 30 %), which is checked as such rather than hidden.
"""

from __future__ import annotations

from tirebench_identification.friction_fit import fit_friction
from tirebench_identification.friction_observation import observe_friction
from tirebench_identification.sensors import SensorChain, measure_run

FINE_SENSORS = dict(counts_per_revolution=65536, friction="measured", friction_noise=0.002)
SEEDS = 20
Z95 = 1.959964


def test_intervals_cover_the_truth_over_twenty_seeds(distributed_runs, nominal, true_values):
    truth = dict(true_values["lugre_distributed"])
    truth["static_excess"] = truth["static_friction"] - truth["coulomb_friction"]
    names = ("bristle_stiffness", "bristle_damping", "coulomb_friction", "static_excess")
    hits = dict.fromkeys((*names, "static_friction"), 0)
    widest = dict.fromkeys(hits, 0.0)
    for seed in range(SEEDS):
        observations = [
            observe_friction(
                measure_run(
                    distributed_runs[run],
                    nominal,
                    SensorChain(seed=1000 + 2 * seed + k, **FINE_SENSORS),
                )
            )
            for k, run in enumerate(("sweep", "steps"))
        ]
        fit = fit_friction(observations, nominal, nominal.friction)
        for name in hits:
            estimate = fit.estimate(name)
            half_width = Z95 * estimate.standard_error
            hits[name] += abs(estimate.value - truth[name]) <= half_width
            widest[name] = max(widest[name], half_width / abs(truth[name]))
    assert all(count >= 16 for count in hits.values()), hits
    for name in ("bristle_stiffness", "bristle_damping", "static_friction"):
        assert widest[name] < 0.10, (name, widest)
    # μ_c and μ_s − μ_c: covered, but not to 10 % from a sweep and steps (module docstring)
    assert widest["coulomb_friction"] < 0.5 and widest["static_excess"] < 0.5, widest
