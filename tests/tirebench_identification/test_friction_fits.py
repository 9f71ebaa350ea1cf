"""Parameter recovery: runs of a bench with known friction are fitted back (docs/model.md §3).

Tolerances (stated in docs/identification.md):

- noise-free runs: every free parameter within 0.5 % (distributed and lumped-rolling
  models) or 3 % (the lumped model's μ_c, which its small slips barely reach); the
  limit is the replay's numerical error (≈ 2·10⁻⁵ in μ), not the fit;
- runs through the sensors (65536-count encoders, torque-sensor μ with 0.002 noise,
  5 mA current noise): every estimate within 3 reported standard errors of the truth.
  With the default 4096-count encoders the slip noise biases σ1 beyond that
  (errors-in-variables; the documentation gives the numbers).
"""

from __future__ import annotations

import numpy as np
import pytest

from tirebench_identification.friction_fit import fit_dynamic, fit_friction, fit_static
from tirebench_identification.friction_observation import observe_friction
from tirebench_identification.model_parameters import (
    FitSetupError,
    Parameterization,
    default_start,
    true_vector,
)
from tirebench_identification.sensors import SensorChain, measure_run
from tirebench_model.friction import make_friction_model
from tirebench_model.parameters import load_friction_preset

FINE_SENSORS = dict(counts_per_revolution=65536, friction="measured", friction_noise=0.002)


def _relative_errors(fit, truth):
    values = truth.friction.values
    return {
        e.name: (e.value - getattr(values, e.name)) / getattr(values, e.name)
        for e in fit.estimates
        if hasattr(values, e.name)
    }


def _z_scores(fit, truth):
    values = truth.friction.values
    scores = {}
    for e in fit.estimates:
        true = getattr(values, e.name, None)
        if true is None:
            true = (
                values.static_friction - values.coulomb_friction
                if e.name == "static_excess"
                else None
            )
        if true is not None:
            scores[e.name] = (e.value - true) / e.standard_error
    return scores


@pytest.fixture(scope="module")
def noise_free_distributed_fit(distributed_runs, distributed_truth, nominal):
    observations = [observe_friction(distributed_runs[k]) for k in ("sweep", "steps")]
    return fit_friction(observations, nominal, nominal.friction)


def test_distributed_model_is_recovered_from_noise_free_runs(
    noise_free_distributed_fit, distributed_truth
):
    fit = noise_free_distributed_fit
    assert fit.kind == "dynamic" and fit.solution.success
    errors = _relative_errors(fit, distributed_truth)
    assert set(errors) >= {
        "bristle_stiffness",
        "bristle_damping",
        "coulomb_friction",
        "static_friction",
    }
    assert max(abs(e) for e in errors.values()) < 5e-3, errors
    assert fit.rms < 1e-4


@pytest.fixture(scope="module")
def measured_distributed_fit(distributed_runs, nominal):
    observations = [
        observe_friction(
            measure_run(distributed_runs[k], nominal, SensorChain(seed=seed, **FINE_SENSORS))
        )
        for seed, k in enumerate(("sweep", "steps"))
    ]
    return fit_friction(observations, nominal, nominal.friction)


def test_uncertainty_covers_the_truth_with_sensor_noise(
    measured_distributed_fit, distributed_truth, true_values
):
    fit = measured_distributed_fit
    scores = _z_scores(fit, distributed_truth)
    assert set(scores) >= {
        "bristle_stiffness",
        "bristle_damping",
        "coulomb_friction",
        "static_excess",
    }
    assert all(abs(z) < 3.0 for z in scores.values()), scores
    # ... and the uncertainty is not so wide that it says nothing.
    truth = true_values["lugre_distributed"]
    assert fit.estimate("bristle_damping").standard_error < 0.1 * truth["bristle_damping"]
    assert fit.estimate("bristle_stiffness").standard_error < 0.05 * truth["bristle_stiffness"]


@pytest.mark.parametrize("model", ["lugre_lumped_rolling", "lugre_lumped"])
def test_lumped_models_are_recovered(model, lumped_runs, nominal, true_values):
    truth, runs = lumped_runs[model]
    fit = fit_dynamic(
        [observe_friction(r) for r in runs], nominal, default_start(model, nominal.friction)
    )
    errors = _relative_errors(fit, truth)
    tolerance = {"coulomb_friction": 3e-2 if model == "lugre_lumped" else 5e-3}
    assert set(errors) >= {
        "bristle_stiffness",
        "bristle_damping",
        "coulomb_friction",
        "static_friction",
    }
    for name, error in errors.items():
        assert abs(error) < tolerance.get(name, 5e-3), (name, error)
    if model == "lugre_lumped_rolling":
        assert fit.estimate("rolling_coefficient").value == pytest.approx(
            true_values[model]["rolling_coefficient"], rel=5e-3
        )


def _curve_error(fit, truth, bench, speed):
    """Largest |μ_fit − μ_true| of the quasi-static curves over the fitted points' λ range at
    ``speed``."""
    lam = np.linspace(float(fit.points.slip_ratio.min()), 0.0, 19)
    slip = np.where(lam < 0.0, lam * speed / (1.0 + lam), lam * speed)
    w2 = np.full(lam.size, speed / bench.roller_radius)
    fitted = make_friction_model(bench, fit.friction).steady_map(slip, w2)
    return float(np.max(np.abs(fitted - make_friction_model(bench, truth).steady_map(slip, w2))))


@pytest.mark.parametrize("preset", ["burckhardt_dry_asphalt", "magic_formula_dry"])
def test_static_maps_are_recovered_as_curves(preset, static_map_runs, nominal):
    """The maps' four parameters are strongly correlated over the reachable slips (the current
    limit caps
    |μ| near 0.45: |λ| ≲ 0.03 on these dry-road maps), so what noise-free data must recover is the
    curve."""
    truth = load_friction_preset(preset)
    start = load_friction_preset(
        preset,
        **(
            {"c1": 1.1, "c2": 20.0}
            if preset.startswith("burck")
            else {"stiffness_factor": 8.0, "peak_factor": 0.9}
        ),
    )
    fit = fit_static([observe_friction(r) for r in static_map_runs[preset]], nominal, start)
    for speed in (4.0, 8.0):
        assert _curve_error(fit, truth, nominal, speed) < 1e-3
    assert fit.rms < 1e-4


def test_static_map_uncertainty_covers_the_truth(static_map_runs, nominal):
    """Burckhardt's C3 (the fall beyond the peak) is out of reach: with it free the fit puts it on
    its
    bound and says so; with it held, the others' uncertainties cover the truth."""
    truth = load_friction_preset("burckhardt_dry_asphalt")
    observations = [
        observe_friction(measure_run(r, nominal, SensorChain(seed=7 + k, **FINE_SENSORS)))
        for k, r in enumerate(static_map_runs["burckhardt_dry_asphalt"])
    ]
    start = load_friction_preset("burckhardt_dry_asphalt", c1=1.1, c2=20.0)
    everything = fit_static(observations, nominal, start)
    assert (
        any(e.status.startswith("at ") and np.isnan(e.standard_error) for e in everything.estimates)
        or abs(everything.estimate("c3").value - truth.values.c3)
        < 3.0 * everything.estimate("c3").standard_error
    )
    fit = fit_static(observations, nominal, start, free=["c1", "c2", "c4"])
    parameterization = Parameterization.create(truth, "static", ["c1", "c2", "c4"])
    error = np.array([e.value for e in fit.estimates]) - true_vector(parameterization, truth)
    # The truth's Mahalanobis distance from the estimate: χ² with 3 degrees of freedom, p = 0.001 at
    # 16.3.
    assert float(error @ np.linalg.inv(fit.solution.covariance) @ error) < 16.3
    assert _curve_error(fit, truth, nominal, 8.0) < 0.01
    assert not fit.diagnostics.structured, fit.diagnostics.describe()


def test_fit_setup_errors_name_what_is_wrong(nominal):
    with pytest.raises(FitSetupError, match="bristle_damping.*steady state"):
        Parameterization.create(
            nominal.friction, "static", ["bristle_stiffness", "bristle_damping"]
        )
    with pytest.raises(FitSetupError, match="no internal state"):
        Parameterization.create(load_friction_preset("burckhardt_dry_asphalt"), "dynamic")
    with pytest.raises(FitSetupError, match="cannot fit c1"):
        Parameterization.create(nominal.friction, "dynamic", ["c1"])
