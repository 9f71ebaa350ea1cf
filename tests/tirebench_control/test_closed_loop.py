"""Closed-loop runs (issue 5 "done when"): nominal Lyapunov decay, dynamic friction, k_ω.

Runs are short where the property is local in time (the decay from initial
errors, the response to a kick) and are computed once per module, two at a
time (:func:`tirebench_control.comparison.execute_all`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tirebench_control.closed_loop import ClosedLoopResult
from tirebench_control.comparison import RunSpec, controller_map, execute_all
from tirebench_control.metrics import SETTLING_BAND
from tirebench_control.rate_estimates import (
    roller_speed_error_decay_rate,
    slip_error_decay_rate_quasi_static,
)
from tirebench_model.dynamics import BenchDynamics
from tirebench_model.friction import make_friction_model
from tirebench_model.parameters import BenchParameters

#: The four speed-commanded maneuvers of the `bench` set (docs/model.md §4); conftest builds them.
BENCH_MANEUVERS = ("constant", "ramp", "sinusoid", "braking_ramp")

#: Length of the nominal runs [s]: past the decay from the initial errors and
#: past the first speed corner (t = 1 s ± 0.1 s) of the ramps, where the
#: zero-order-hold floor is largest; the sinusoid's largest V̇_ed is at t ≈ 1.4 s.
NOMINAL_DURATION = {"constant": 0.5, "ramp": 1.3, "sinusoid": 1.6, "braking_ramp": 1.3}
INITIAL_SLIP_ERROR = 0.05  # s̃(0) [m/s]
INITIAL_CURRENT_ERROR = 0.1  # z̃(0) [A]
KICK_TIME, KICK_SLIP = 0.1, 0.02  # [s], [m/s]
SPEED_OFFSET = 0.2  # Δv(0) [m/s]
ROLLER_SPEED_GAIN = 4.0  # k_ω [1/s]


def _nominal(maneuver: str, period: float = 1e-3, duration: float | None = None) -> RunSpec:
    return RunSpec(
        maneuver,
        plant_friction="stateless",
        slip_error=INITIAL_SLIP_ERROR,
        current_error=INITIAL_CURRENT_ERROR,
        control_period=period,
        duration=NOMINAL_DURATION[maneuver] if duration is None else duration,
    )


SPECS = {
    **{("nominal", m): _nominal(m) for m in BENCH_MANEUVERS},
    ("nominal_half_period", "ramp"): _nominal("ramp", period=5e-4),
    ("undisturbed", "constant"): RunSpec("constant", duration=0.35),
    ("kicked", "constant"): RunSpec(
        "constant", duration=0.35, slip_kicks=((KICK_TIME, KICK_SLIP),)
    ),
    ("k_omega_0", "constant"): RunSpec(
        "constant", plant_friction="stateless", speed_offset=SPEED_OFFSET, duration=7.0
    ),
    ("k_omega", "constant"): RunSpec(
        "constant",
        plant_friction="stateless",
        speed_offset=SPEED_OFFSET,
        duration=1.5,
        gains=(("roller_speed_gain", ROLLER_SPEED_GAIN),),
    ),
}


@pytest.fixture(scope="module")
def runs() -> dict[tuple[str, str], ClosedLoopResult]:
    keys = list(SPECS)
    return dict(zip(keys, execute_all([SPECS[k] for k in keys], workers=2), strict=True))


def _lyapunov_rate_from_plant(
    result: ClosedLoopResult, params: BenchParameters
) -> tuple[np.ndarray, np.ndarray]:
    """(dW/dt from the plant's right-hand side at each sample, −γ2·f·s̃² − β·z̃²)."""
    s = result.series
    dynamics = BenchDynamics(params, make_friction_model(params), stateless_friction=True)
    rate = np.empty(s["time"].size - 1)
    for k in range(rate.size):
        di, dw1, dw2, _, _ = dynamics.derivatives(
            s["current"][k],
            s["tire_speed"][k],
            s["roller_speed"][k],
            0.0,
            s["voltage_applied"][k],
            0.0,
        )
        slip_rate = params.roller_radius * dw2 - params.tire_radius * dw1
        slip_error_rate = slip_rate - result.reference["slip_velocity_rate"][k]
        current_error_rate = di - s["current_reference_rate"][k]
        rate[k] = (
            s["slip_velocity_error"][k] * slip_error_rate
            + s["current_error"][k] * current_error_rate
        )
    design = -50.0 * s["slip_velocity_error"][:-1] ** 2 - 500.0 * s["current_error"][:-1] ** 2
    return rate, design


def _zoh_floor(result: ClosedLoopResult, params: BenchParameters) -> float:
    """Predicted W floor: z̃ ≈ V̇_ed·T/(2·L·β) (the held voltage lags the law by T/2 on average)."""
    period = result.control_period
    v_dot = float(np.max(np.abs(np.diff(result.reference["voltage"])))) / period
    current_floor = v_dot * period / (2.0 * params.armature_inductance * 500.0)
    return 0.5 * current_floor**2


@pytest.mark.parametrize("maneuver", BENCH_MANEUVERS)
def test_nominal_lyapunov_identity_at_every_sample(
    runs: dict, bench: BenchParameters, maneuver: str
) -> None:
    """μ = μ̂, no clipping: dW/dt from the plant's RHS = −γ2·f·s̃² − β·z̃² at every sample."""
    result = runs["nominal", maneuver]
    assert result.voltage_clip_count == 0 and not np.any(result.saturated)
    rate, design = _lyapunov_rate_from_plant(result, bench)
    scale = 50.0 * result.slip_velocity_error[:-1] ** 2 + 500.0 * result.current_error[:-1] ** 2
    assert np.all(np.abs(rate - design) <= 1e-9 * scale + 1e-13)


@pytest.mark.parametrize("maneuver", BENCH_MANEUVERS)
def test_nominal_lyapunov_decreases_to_the_zero_order_hold_floor(
    runs: dict, bench: BenchParameters, maneuver: str
) -> None:
    """Sampled W falls monotonically from W(0) until a floor ∝ T² set by the zero-order hold."""
    result = runs["nominal", maneuver]
    w = result.lyapunov
    assert w[0] == pytest.approx(
        0.5 * INITIAL_SLIP_ERROR**2 + 0.5 * INITIAL_CURRENT_ERROR**2, rel=1e-9
    )
    rises = np.flatnonzero(np.diff(w) > 0.0)
    first_rise = int(rises[0]) if rises.size else w.size - 1
    assert (
        first_rise * result.control_period > 0.15
    )  # the decay from the initial errors is monotone
    floor = _zoh_floor(result, bench)
    # Observed: max W after the first rise = 1.2 × the prediction on the ramps and the sinusoid;
    # ≈ 3·10⁻¹⁴ A² on the constant maneuver (V̇_ed = 0 there, W(0) = 6.25·10⁻³ A²).
    assert w[first_rise] <= 2.0 * floor + 1e-12
    assert np.max(w[first_rise:]) <= 2.0 * floor + 1e-12
    if maneuver != "constant":
        assert np.max(w[first_rise:]) >= 0.5 * floor


def test_zero_order_hold_floor_scales_with_the_period_squared(
    runs: dict, bench: BenchParameters
) -> None:
    full, half = runs["nominal", "ramp"], runs["nominal_half_period", "ramp"]

    def floor(result: ClosedLoopResult) -> float:
        w = result.lyapunov
        return float(np.max(w[result.time >= 0.5]))

    ratio = floor(full) / floor(half)
    assert 3.5 < ratio < 4.5  # W ∝ T² (observed 4.0)


def test_dynamic_friction_slip_decay_matches_quasi_static_estimate(
    runs: dict, bench: BenchParameters
) -> None:
    """lugre_distributed plant, kick of s by +0.02 m/s at 8 m/s: s̃ decays at f/(1 +
    c3·σ1·∂μ̂/∂s/σ0)."""
    base, kicked = runs["undisturbed", "constant"], runs["kicked", "constant"]
    difference = kicked.slip_velocity_error - base.slip_velocity_error
    after = kicked.time - KICK_TIME
    assert difference[np.argmin(np.abs(after))] == pytest.approx(KICK_SLIP, rel=1e-9)
    window = (after >= 0.03 - 1e-9) & (after <= 0.2 + 1e-9)
    fitted = -np.polyfit(after[window], np.log(np.abs(difference[window])), 1)[0]
    lugre = bench.friction.values
    estimate = slip_error_decay_rate_quasi_static(
        bench,
        controller_map("bench", "plant"),
        50.0,
        float(base.reference["slip_velocity"][0]),
        float(base.reference["roller_speed"][0]),
        lugre.bristle_stiffness,
        lugre.bristle_damping,
    )
    assert estimate == pytest.approx(7.4, abs=0.05)  # docs/model.md §5: ≈ 7.4 1/s instead of f = 50
    assert fitted == pytest.approx(estimate, rel=0.10)  # observed 7.58 vs 7.42 (2 %)


def _fitted_decay_rate(time: np.ndarray, error: np.ndarray, start: float, stop: float) -> float:
    window = (time >= start) & (time <= stop)
    return float(-np.polyfit(time[window], np.log(np.abs(error[window])), 1)[0])


def test_roller_speed_feedback_shortens_settling(runs: dict, bench: BenchParameters) -> None:
    """Constant 8 m/s from Δv(0) = 0.2 m/s: ω̃2 decays at ≈ k_ω + ℓ' + (F_n·R2/I2)·∂μ̂/∂ω2
    (docs/model.md §5)."""
    thesis, fed_back = runs["k_omega_0", "constant"], runs["k_omega", "constant"]
    mu_hat = controller_map("bench", "plant")
    s_d = float(thesis.reference["slip_velocity"][0])
    w2d = float(thesis.reference["roller_speed"][0])
    rates = {}
    for gain, result in ((0.0, thesis), (ROLLER_SPEED_GAIN, fed_back)):
        estimate = roller_speed_error_decay_rate(bench, mu_hat, s_d, w2d, gain)
        fitted = _fitted_decay_rate(
            result.time, result.roller_speed_error, 0.2, min(1.0, 4.0 / estimate) + 0.2
        )
        assert fitted == pytest.approx(estimate, rel=0.05)
        settling = result.metrics.roller_speed_error.settling_time
        assert settling == pytest.approx(math.log(1.0 / SETTLING_BAND) / estimate, rel=0.10)
        rates[gain] = estimate
    assert rates[0.0] == pytest.approx(0.69, abs=0.01)  # docs/model.md §5: time constant ≈ 1.5 s
    assert (
        fed_back.metrics.roller_speed_error.settling_time
        < 0.25 * thesis.metrics.roller_speed_error.settling_time
    )
