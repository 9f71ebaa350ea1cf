"""Backstepping on a bench with a gearbox (gear_ratio n = 2.5, docs/model.md §2, §5).

Trajectory inversion, controller and plant all read the tire-axis constants
n·K_m, n·K_f, I1 + n²·J_m: from the same initial errors the slip error decays
as on the direct-drive bench (the §5 error dynamics do not depend on the
motor constants), and a controller built for n = 1 on the geared plant does not.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tirebench_control.closed_loop import (
    ClosedLoopResult,
    initial_state_with_errors,
    run_closed_loop,
)
from tirebench_control.controller_factory import build_controller
from tirebench_model.friction import make_friction_model
from tirebench_model.parameters import BenchParameters
from tirebench_trajectory.maneuver_presets import load_maneuver

PERIOD, STEPS = 1e-3, 400
SLIP_ERROR, CURRENT_ERROR = 0.05, 0.1  # s̃(0) [m/s], z̃(0) [A]


def _run(plant: BenchParameters, model: BenchParameters) -> ClosedLoopResult:
    """The plant ``plant`` under a reference and controller built from ``model``."""
    mu_hat = make_friction_model(model)
    reference = load_maneuver("constant").trajectory(model, mu_hat).sample_steps(PERIOD)
    controller = build_controller("backstepping", model, mu_hat)
    initial = initial_state_with_errors(
        reference, model, controller, slip_error=SLIP_ERROR, current_error=CURRENT_ERROR
    )
    return run_closed_loop(
        plant,
        reference,
        controller,
        control_period=PERIOD,
        initial=initial,
        stateless_friction=True,
        steps=STEPS,
        track_energy=True,
    )


def _final_slip_error(result: ClosedLoopResult) -> float:
    tail = slice(-50, None)
    return float(
        np.max(np.abs(result.slip_velocity[tail] - result.reference["slip_velocity"][tail]))
    )


def test_geared_bench_tracks_like_the_direct_drive(bench: BenchParameters) -> None:
    geared = dataclasses.replace(bench, gear_ratio=2.5)
    direct = _run(bench, bench)
    with_gear = _run(geared, geared)
    ignored = _run(geared, bench)
    direct_error, gear_error = _final_slip_error(direct), _final_slip_error(with_gear)
    # Both decay from s̃(0) = 0.05 m/s to the integration floor (≈ 1e-7 m/s here).
    assert direct_error < 1e-5 and gear_error < 1e-5
    # The geared run needs 1/n of the current for the same tire torque.
    assert float(np.median(with_gear.current)) == pytest.approx(
        float(np.median(direct.current)) / 2.5, rel=1e-3
    )
    # Ignoring the gearbox (n = 1 in reference and controller) leaves a large error.
    assert _final_slip_error(ignored) > 1e3 * gear_error
    # The plant's energy ledger closes with the gearbox as without it.
    assert with_gear.plant_energy is not None
    assert abs(with_gear.plant_energy.residual) < 1e-6 * with_gear.plant_energy.electrical
