"""Simulated bench runs shared by the identification tests (session scope: they are the expensive
part).

The "true" benches differ from the nominal `bench` set the nodes (and the
bags' run metadata) know: the fits must find the truth, not read it back.

Runs are kept short: the shipped traction sweep from 8 m/s (9 s) and the slip
steps and reversals (3.6 s), plus one period of the slip oscillation (a
held-out run with hysteresis) defined here.
"""

from __future__ import annotations

import dataclasses

import pytest

from tirebench_identification.procedures import calibration_procedures, identification_procedures
from tirebench_identification.simulated_runs import (
    bench_supervisor,
    simulate_maneuver,
    simulate_procedure,
)
from tirebench_identification.simulated_study import TRUE_BENCH, TRUE_FRICTION
from tirebench_model.parameters import load_friction_preset, load_parameter_set
from tirebench_trajectory.maneuver_presets import maneuver_from_mapping

# : The friction the simulated bench really has (cdw1999 with other σ0, σ1, μ_c, μ_s; v_s, α, σ2 as
# nominal)
#: and its true motor and roller: those of the shipped simulated study.
TRUE_DISTRIBUTED = TRUE_FRICTION


@pytest.fixture(scope="session")
def true_values():
    """The true parameter values of the simulated benches, by bench."""
    return {"lugre_distributed": TRUE_DISTRIBUTED, **TRUE_LUMPED, "bench": TRUE_BENCH}


@pytest.fixture(scope="session")
def nominal():
    return load_parameter_set("bench")


@pytest.fixture(scope="session")
def procedures():
    return identification_procedures()


@pytest.fixture(scope="session")
def oscillation():
    """One period of the shipped slip oscillation (-0.09 ... +0.04), 5.2 s: a run with
    hysteresis."""
    return maneuver_from_mapping(
        {
            "duration": 5.2,
            "initial_speed": 8.0,
            "slip_ratio": {
                "type": "polyline",
                "times": [0.5, 1.115, 3.115, 4.731],
                "values": [0.0, 0.04, -0.09, 0.0],
                "blend_time": 0.3,
            },
        },
        "slip_oscillation_short",
        "test",
    )


@pytest.fixture(scope="session")
def distributed_truth(nominal):
    return nominal.with_friction(load_friction_preset("cdw1999", **TRUE_DISTRIBUTED))


@pytest.fixture(scope="session")
def distributed_runs(distributed_truth, nominal, procedures, oscillation):
    """Noise-free runs of the true distributed-LuGre bench (controller on the nominal bench)."""
    return {
        name: simulate_maneuver(distributed_truth, maneuver, nominal=nominal)
        for name, maneuver in (
            ("sweep", procedures["sweep_traction_from_8"]),
            ("steps", procedures["slip_steps_and_reversals"]),
            ("oscillation", oscillation),
        )
    }


@pytest.fixture(scope="session")
def stribeck_run(distributed_truth, nominal, procedures):
    """The noise-free Stribeck run-ups on the true distributed-LuGre bench, with the plant node's
    default safety trips; returns the run and whether a trip fired."""
    supervisor = bench_supervisor(distributed_truth)
    run = simulate_maneuver(
        distributed_truth,
        procedures["stribeck_run_ups_from_2"],
        nominal=nominal,
        supervisor=supervisor,
    )
    return run, supervisor.tripped


@pytest.fixture(scope="session")
def static_map_runs(nominal, procedures):
    """Noise-free traction sweeps of benches with static-map friction (Burckhardt, Magic Formula).

    The slip controller runs with the true map (an experimenter's second pass,
    after a first fit): with the nominal bench's much flatter distributed map
    the realised slip would stay below |λ| ≈ 0.025 (docs/model.md §5: the slip
    error settles where the map mismatch balances the feedback).
    """
    runs = {}
    for preset in ("burckhardt_dry_asphalt", "magic_formula_dry"):
        truth = nominal.with_friction(load_friction_preset(preset))
        runs[preset] = [
            simulate_maneuver(
                truth,
                procedures["sweep_traction_from_8"],
                nominal=nominal,
                controller_map=truth.friction,
            )
        ]
    return runs


@pytest.fixture(scope="session")
def calibration_truth(nominal):
    # The calibration never uses the friction model; a static map keeps the simulation cheap.
    return dataclasses.replace(nominal, **TRUE_BENCH).with_friction(
        load_friction_preset("burckhardt_dry_asphalt")
    )


@pytest.fixture(scope="session")
def calibration_runs(calibration_truth, nominal):
    return [
        simulate_procedure(calibration_truth, procedure, nominal=nominal)
        for name, procedure in calibration_procedures().items()
        if not name.endswith("_24v")
    ]


#: Lumped-model truths: cdw1999 values with other σ0, σ1, μ_s (and κ for the rolling model).
TRUE_LUMPED = {
    "lugre_lumped_rolling": dict(
        bristle_stiffness=34.0, bristle_damping=5.5, static_friction=0.95, rolling_coefficient=5.5
    ),
    "lugre_lumped": dict(bristle_stiffness=34.0, bristle_damping=5.5, static_friction=0.95),
}


@pytest.fixture(scope="session")
def lumped_runs(nominal, procedures):
    """Noise-free slip steps and reversals on benches whose friction is a lumped LuGre model.

    The controller runs the nominal bench's (distributed) map: the lumped
    model's own map jumps at s = 0 and cannot be inverted (docs/model.md §4).
    """
    runs = {}
    for model, values in TRUE_LUMPED.items():
        truth = nominal.with_friction(load_friction_preset("cdw1999", model=model, **values))
        runs[model] = (
            truth,
            [simulate_maneuver(truth, procedures["slip_steps_and_reversals"], nominal=nominal)],
        )
    return runs
