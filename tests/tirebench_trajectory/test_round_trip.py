"""Round trip (issue 4): V_ed open loop into the bench model reproduces v_d and s_d.

The plant is the plant library's :func:`~tirebench_model.simulation.simulate`
(fixed-step RK4, the real-time integrator) with stateless friction equal to
the controller's map, started on the reference (steady start).  The voltage
is held over each 1 ms period (zero-order hold) at its value at the period's
midpoint, which makes the hold error second order in the period; what is
left is that error and the integrator's.

Stated tolerance: |v − v_d| ≤ 1e-5 m/s and |s − s_d| ≤ 1e-5 m/s over the
whole run (observed ≤ 5e-7 and ≤ 1.4e-6 on ``bench``), |i − i_ad| ≤ 1e-3 A
(observed ≤ 2.2e-4 A, largest at the ramp corners where di_ad/dt peaks).
"""

from __future__ import annotations

import numpy as np
import pytest

from tirebench_model.simulation import simulate_open_loop
from tirebench_trajectory.initial_state import initial_bench_state

PERIOD = 1e-3
SPEED_TOLERANCE = 1e-5
SLIP_TOLERANCE = 1e-5
CURRENT_TOLERANCE = 1e-3


@pytest.mark.parametrize("name", ["ramp", "sinusoid", "slip_steps"])
def test_feedforward_voltage_reproduces_the_reference(bench, bench_trajectories, name: str) -> None:
    trajectory = bench_trajectories[name]
    steps = trajectory.step_count(PERIOD) - 1
    reference = trajectory.sample_steps(PERIOD)
    midpoint_voltage = trajectory.sample((np.arange(steps) + 0.5) * PERIOD).voltage

    def voltage(t: float) -> float:
        return float(midpoint_voltage[min(int(round(t / PERIOD)), steps - 1)])

    start = initial_bench_state(reference, bench)
    run = simulate_open_loop(
        bench,
        voltage,
        trajectory.duration,
        control_period=PERIOD,
        initial=start.as_initial_state(),
        friction_model=trajectory.friction_map,
        stateless_friction=True,
        integrator="fixed_step",
        track_energy=False,
    )
    series = run.series
    assert run.voltage_clip_count == 0
    np.testing.assert_allclose(
        series["roller_surface_speed"], reference.roller_surface_speed, rtol=0, atol=SPEED_TOLERANCE
    )
    np.testing.assert_allclose(
        series["slip_velocity"], reference.slip_velocity, rtol=0, atol=SLIP_TOLERANCE
    )
    np.testing.assert_allclose(series["current"], reference.current, rtol=0, atol=CURRENT_TOLERANCE)
