"""A model fitted to data made by another model says so: residual structure, not a forced good fit.

Data: the true distributed-LuGre bench through fine sensors (65536-count encoders, torque-sensor μ).
Even the right model leaves some structure at the 3·10⁻⁴ level there (the slip noise through the
model, errors-in-variables), so the comparisons are of sizes, not of a bare pass/fail of one
p-value.
"""

from __future__ import annotations

import pytest

from tirebench_identification.friction_fit import evaluate_model, fit_friction
from tirebench_identification.friction_observation import observe_friction
from tirebench_identification.model_parameters import default_start
from tirebench_identification.residual_diagnostics import diagnose
from tirebench_identification.sensors import SensorChain, measure_run
from tirebench_model.friction import make_friction_model


@pytest.fixture(scope="module")
def observed(distributed_runs, nominal):
    chain = dict(counts_per_revolution=65536, friction="measured", friction_noise=0.002)
    return {
        name: observe_friction(measure_run(run, nominal, SensorChain(seed=20 + k, **chain)))
        for k, (name, run) in enumerate(distributed_runs.items())
    }


@pytest.fixture(scope="module")
def fits(observed, nominal):
    training = [observed["sweep"], observed["steps"]]
    return {
        model: fit_friction(training, nominal, default_start(model, nominal.friction))
        for model in ("lugre_distributed", "lugre_lumped", "burckhardt")
    }


def test_the_thesis_lumped_model_cannot_hide_its_misfit(fits):
    right, wrong = fits["lugre_distributed"], fits["lugre_lumped"]
    assert wrong.diagnostics.structured
    assert "STRUCTURED" in wrong.report()
    assert wrong.diagnostics.binned.p_value < 1e-20 and wrong.diagnostics.runs_p_value < 1e-10
    assert wrong.rms > 30.0 * right.rms
    # The right model's residuals carry no trend along λ.
    assert right.diagnostics.binned.p_value > 1e-3


def test_a_static_map_misses_the_hysteresis_of_a_held_out_run(fits, observed, nominal):
    held_out = observed["oscillation"]
    results = {}
    for model in ("lugre_distributed", "burckhardt"):
        evaluation = evaluate_model(make_friction_model(nominal, fits[model].friction), held_out)
        results[model] = (evaluation, diagnose([evaluation.error], [held_out.slip_ratio]))
    (right, right_tests), (static, static_tests) = (
        results["lugre_distributed"],
        results["burckhardt"],
    )
    assert static.rms > 10.0 * right.rms
    assert static.dynamic_rms > static.quasi_static_rms  # its error is where the slip moves
    assert static_tests.structured and static_tests.lag1_autocorrelation > 0.5
    assert static_tests.ljung_box_p_value < 1e-10
    assert right_tests.lag1_autocorrelation < 0.3
