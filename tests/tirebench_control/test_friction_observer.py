"""Friction-state observer (docs/model.md §5.1, issue 19 "done when").

Closed-loop runs on `bench` (lugre_distributed plant, N = 50) are computed once
per module, two at a time.  The analysis (docs/observer.md) is checked along
the continuous flow of plant + observer the way test_backstepping_law checks W:
dW/dt by a central difference of W re-evaluated by the controller, compared
with −γ2·f·s̃² − β·z̃² − ε·(γ2·c3·s̃ + ψ·z̃), ε = μ − μ̂, ψ from finite
differences of i* — nothing of the law's own di*/dt is used.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from tirebench_control.backstepping import BacksteppingController
from tirebench_control.closed_loop import ClosedLoopResult, run_closed_loop
from tirebench_control.comparison import RunSpec, execute_all, friction_variant, reference_samples
from tirebench_control.controller_factory import build_controller
from tirebench_control.friction_observer import FrictionStateObserver, ObserverSettings
from tirebench_control.gains import BacksteppingGains, GainError
from tirebench_control.map_fitting import fit_steady_map
from tirebench_control.signals import Measurement, reference_point
from tirebench_control.slip_dynamics import SlipDynamics
from tirebench_model.dynamics import BenchDynamics
from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import BenchParameters
from tirebench_trajectory.initial_state import initial_bench_state
from tirebench_trajectory.reference_trajectory import ReferenceTrajectory

KICK_TIME, KICK_SLIP = 0.1, 0.02  # as in test_closed_loop [s], [m/s]
F, BETA = 50.0, 500.0
SIGMA0_UP = (("bristle_stiffness", 48.0),)  # plant σ0 × 1.2 (cdw1999: 40 1/m)
INJECTION_GAINS = (0.0, 1.0, 10.0, 100.0)
LAST_CORNER = 5.0  # ramp 4 → 8 m/s at 1 m/s² from t = 1 s
FLOW_STEP = 2e-6
FINE_PERIOD = 2.5e-4  # [s], towards the continuous-time limit of the design

SPECS = {
    "base": RunSpec("constant", duration=0.35, observer="model"),
    "kicked": RunSpec(
        "constant", duration=0.35, observer="model", slip_kicks=((KICK_TIME, KICK_SLIP),)
    ),
    "base_fine": RunSpec("constant", duration=0.25, observer="model", control_period=FINE_PERIOD),
    "kicked_fine": RunSpec(
        "constant",
        duration=0.25,
        observer="model",
        control_period=FINE_PERIOD,
        slip_kicks=((KICK_TIME, KICK_SLIP),),
    ),
    # one sinusoid period (5 s) after the first second; the ramp to 2 s past its last corner
    "sinusoid_none": RunSpec("sinusoid", duration=6.0),
    "sinusoid_model": RunSpec("sinusoid", observer="model", duration=6.0),
    "ramp_none": RunSpec("ramp", duration=7.0),
    "ramp_model": RunSpec("ramp", observer="model", duration=7.0),
    **{
        f"injection_{gain:g}": RunSpec(
            "sinusoid",
            observer="injection",
            observer_gain=gain,
            plant_overrides=SIGMA0_UP,
            duration=3.0,
        )
        for gain in INJECTION_GAINS
    },
}


@pytest.fixture(scope="module")
def runs() -> dict[str, ClosedLoopResult]:
    keys = list(SPECS)
    return dict(zip(keys, execute_all([SPECS[k] for k in keys], workers=2), strict=True))


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x)))


def _decay_window_rate(time: np.ndarray, error: np.ndarray, start: int, kick: float) -> float:
    """Rate fitted to log|error| while it falls from 80 % to 5 % of the kick (first passage)."""
    chosen = []
    for k in range(start, error.size):
        magnitude = abs(error[k])
        if magnitude < 0.05 * kick:
            break
        if magnitude <= 0.8 * kick:
            chosen.append(k)
    index = np.array(chosen)
    assert index.size >= 5
    return float(-np.polyfit(time[index], np.log(np.abs(error[index])), 1)[0])


def _kick_response(
    base: ClosedLoopResult, kicked: ClosedLoopResult
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    k0 = round(KICK_TIME / kicked.control_period)
    slip = kicked.slip_velocity_error - base.slip_velocity_error
    current = kicked.current_error - base.current_error
    assert slip[k0] == pytest.approx(KICK_SLIP, rel=1e-9)
    return kicked.time - KICK_TIME, slip, current, k0


def test_slip_kick_decays_at_the_designed_rate(runs: dict, bench: BenchParameters) -> None:
    """Observer = plant model: the kick decays at ≥ 0.8·f, as the (s̃, z̃) design dynamics predict.

    The kick steps s by Δs through ω1; the bristles do not jump, but μ does, by
    σ1·Σw·Δs (≈ 0.08), and so does i* = …−c3·μ̂/c7: z̃ jumps by ≈ 0.45 A.  The
    design system ds̃/dt = −f·s̃ − c7·z̃, dz̃/dt = γ2·c7·s̃ − β·z̃ (eigenvalues
    50.5 and 500 1/s) from that (s̃, z̃) gives the independent prediction, which
    the run at T = 0.25 ms matches (continuous-time limit); at T = 1 ms the
    hold makes the fitted rate ≈ 11 % faster still.
    """
    after, slip, current, k0 = _kick_response(runs["base"], runs["kicked"])
    fitted = _decay_window_rate(after, slip, k0, KICK_SLIP)
    assert fitted >= 0.8 * F  # observed 77.5 1/s
    assert current[k0] == pytest.approx(0.45, abs=0.02)  # the friction jump's share (docstring)
    # μ̂ follows μ through the kick: the midpoint update cannot see the jump inside the period
    # (1e-3).
    assert (
        np.max(np.abs(runs["kicked"].friction_coefficient - runs["kicked"].estimated_friction))
        < 2e-3
    )

    after, slip, current, k0 = _kick_response(runs["base_fine"], runs["kicked_fine"])
    fitted_fine = _decay_window_rate(after, slip, k0, KICK_SLIP)
    c7 = SlipDynamics(bench).current_gain
    design = np.array([[-F, -c7], [c7, -BETA]])
    grid = np.arange(0.0, 0.2, FINE_PERIOD)  # fitted on the same sample instants
    predicted = np.array([(expm(design * t) @ np.array([slip[k0], current[k0]]))[0] for t in grid])
    prediction = _decay_window_rate(grid, predicted, 0, KICK_SLIP)
    assert fitted_fine == pytest.approx(prediction, rel=0.05)  # observed 73.5 vs 71.1
    # the gap to the continuous design is the hold's, O(T): 11 % at 1 ms, 3.4 % at 0.25 ms
    coarse_after, coarse_slip, coarse_current, c0 = _kick_response(runs["base"], runs["kicked"])
    coarse_grid = np.arange(0.0, 0.2, runs["kicked"].control_period)
    coarse_prediction = _decay_window_rate(
        coarse_grid,
        np.array(
            [
                (expm(design * t) @ np.array([coarse_slip[c0], coarse_current[c0]]))[0]
                for t in coarse_grid
            ]
        ),
        0,
        KICK_SLIP,
    )
    assert abs(fitted_fine / prediction - 1.0) < 0.5 * abs(fitted / coarse_prediction - 1.0)


def test_sinusoid_slip_error_settles_and_roller_error_grows(runs: dict) -> None:
    """Peak |s̃| ≤ 0.01 m/s after 1 s (0.049 without); ω̃2 worse, as §5.1 predicts.

    Over the whole 10 s: ω̃2 RMS 0.248 → 0.647 rad/s (docs/observer.md), as the
    issue's independent reference; over these 6 s the ratio is 2.7.
    """
    none, model = runs["sinusoid_none"], runs["sinusoid_model"]
    after = model.time >= 1.0
    assert np.max(np.abs(model.slip_velocity_error[after])) <= 0.01
    assert np.max(np.abs(none.slip_velocity_error[after])) == pytest.approx(0.049, abs=0.002)
    assert _rms(model.roller_speed_error) > 2.0 * _rms(none.roller_speed_error)
    assert model.voltage_clip_count == 0 and not np.any(model.saturated)


def test_ramp_slip_error_is_five_times_smaller_and_settles(runs: dict) -> None:
    none, model = runs["ramp_none"], runs["ramp_model"]
    s_none, s_model = none.slip_velocity_error, model.slip_velocity_error
    assert _rms(s_none) >= 5.0 * _rms(s_model)
    assert np.max(np.abs(s_none)) >= 5.0 * np.max(np.abs(s_model))
    assert np.max(np.abs(s_model[model.time >= LAST_CORNER + 0.5])) <= 1e-3
    assert (
        np.max(np.abs(s_none[none.time >= LAST_CORNER + 0.5])) > 1e-3
    )  # the goal is not met without it


def test_injection_converges_for_every_gain_with_sigma0_error(runs: dict) -> None:
    """Plant σ0 × 1.2: L_o ∈ {0, 1, 10, 100} neither diverge nor clip, and more gain leaves less
    s̃."""
    peaks = []
    for gain in INJECTION_GAINS:
        result = runs[f"injection_{gain:g}"]
        assert np.all(np.isfinite(result.voltage_command)) and np.all(
            np.isfinite(result.estimated_friction)
        )
        assert result.voltage_clip_count == 0 and not np.any(result.saturated)
        late = result.time >= 2.0
        assert np.max(np.abs(result.friction_innovation[late])) < 0.02
        peaks.append(float(np.max(np.abs(result.slip_velocity_error[result.time >= 1.0]))))
    assert peaks == sorted(peaks, reverse=True)
    assert peaks[0] > 0.015  # the model copy keeps the σ0 offset (§5.1: ≈ 0.015 m/s)
    assert peaks[-1] <= 0.01 and peaks[-1] < 0.1 * peaks[0]


@pytest.mark.parametrize("gain", [0.0, 10.0, 100.0])
def test_cold_observer_converges_to_the_plant_state(
    bench: BenchParameters, bench_map: FrictionModel, gain: float
) -> None:
    """Plant started steady, observer started cold (μ̂ off by ≈ 1): μ̂ → μ.

    The model copy of the distributed model forgets its start within one patch
    transit L_c/(R1·ω1) ≈ 31 ms (the upwind transport flushes the cells);
    injection slows that transient (measured: 1e-2 at 0.1 s for L_o = 10) but
    converges too, to a lower floor.
    """
    reference = reference_samples("bench", "", "constant", "plant", 1e-3)
    kind = "injection" if gain else "model"
    controller = BacksteppingController(
        bench, bench_map, observer=ObserverSettings(kind, injection_gain=gain)
    )
    initial = initial_bench_state(reference, bench).as_initial_state()
    result = run_closed_loop(
        bench, reference, controller, initial=initial, steps=600, start_mode="cold"
    )
    error = np.abs(result.friction_coefficient - result.estimated_friction)
    assert error[0] > 0.5
    assert np.max(error[(100 if kind == "model" else 450) :]) < 1e-5
    assert np.max(error[550:]) < 1e-7
    assert result.voltage_clip_count == 0


def test_observer_start_state_follows_the_run_start(
    bench: BenchParameters, bench_map: FrictionModel
) -> None:
    reference = reference_samples("bench", "", "constant", "plant", 1e-3)
    for mode in ("steady", "cold"):
        controller = BacksteppingController(bench, bench_map, observer=ObserverSettings("model"))
        initial = initial_bench_state(reference, bench, cold=mode == "cold").as_initial_state()
        result = run_closed_loop(bench, reference, controller, initial=initial, steps=5)
        assert result.estimated_friction[0] == pytest.approx(
            result.friction_coefficient[0], abs=1e-12
        )
        assert (result.friction_state_estimate[0] == 0.0) == (mode == "cold")


def _upwind_matrix(beta: float, c: float, n: int) -> np.ndarray:
    return -(beta + c) * np.eye(n) + c * np.eye(n, k=-1)


@pytest.mark.parametrize("slip", [-0.3, 0.0, 0.05])
def test_distributed_update_is_the_exact_held_input_solution(
    bench: BenchParameters, slip: float
) -> None:
    """One period with s, ω1 and the forcing held equals expm of the upwind scheme (scipy), also at
    s = 0."""
    model = friction_variant("bench", (("cell_count", 20),))
    observer = FrictionStateObserver(bench, model, ObserverSettings("model"))
    rng = np.random.default_rng(3)
    z0 = rng.normal(0.0, 1e-3, 20)
    observer.set_state(z0)
    tire_speed, forcing, dt = 60.0, slip + 0.01, 1e-3
    observer._advance(slip, tire_speed, forcing, dt)  # noqa: SLF001 - the update under test
    beta = model.parameters.bristle_stiffness * abs(slip) / model.stribeck(slip)
    c = bench.tire_radius * tire_speed / model.cell_length
    a = _upwind_matrix(beta, c, 20)
    augmented = np.zeros((21, 21))
    augmented[:20, :20] = a
    augmented[:20, 20] = forcing
    expected = (expm(augmented * dt) @ np.append(z0, 1.0))[:20]
    np.testing.assert_allclose(observer.state, expected, rtol=1e-10, atol=1e-15)


def test_observer_needs_a_lugre_model_and_the_backstepping_law(bench: BenchParameters) -> None:
    static = fit_steady_map(bench, "burckhardt").model
    with pytest.raises(GainError, match="dynamic LuGre"):
        BacksteppingController(bench, static, observer=ObserverSettings("model"))
    with pytest.raises(GainError, match="needs the backstepping law"):
        build_controller(
            "pi",
            bench,
            friction_variant("bench", ()),
            {"control_period": 1e-3},
            ObserverSettings("model"),
        )
    with pytest.raises(GainError, match="'observer' = 'kalman'"):
        ObserverSettings("kalman")
    with pytest.raises(GainError, match="injection_gain"):
        ObserverSettings("injection", injection_gain=-1.0)


# -- the analysis along the continuous flow (docs/observer.md) ----------------------


def _states_near(trajectory: ReferenceTrajectory, params: BenchParameters, count: int, seed: int):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        t = float(rng.uniform(0.2, trajectory.duration - 0.2))
        ref = reference_point(trajectory.sample(np.array([t])), 0)
        if abs(ref.slip_velocity) < 0.08:
            continue  # keep s on one side of the |s| kink
        w2 = ref.roller_speed + rng.uniform(-0.5, 0.5)
        s = ref.slip_velocity + rng.uniform(-0.05, 0.05)
        w1 = (params.roller_radius * w2 - s) / params.tire_radius
        out.append((t, w1, w2, float(rng.uniform(-0.1, 0.1))))
    return out


def _plant_rates(
    plant: BenchDynamics, i: float, w1: float, w2: float, z: np.ndarray, voltage: float
):
    """(di/dt, dω1/dt, dω2/dt, μ) as floats (a one-cell state gives one-element arrays)."""
    di, dw1, dw2, _, mu = plant.derivatives(i, w1, w2, z, voltage, 0.0)
    return tuple(float(np.squeeze(v)) for v in (di, dw1, dw2, mu))


def _law(controller: BacksteppingController, x: Measurement, ref, z_hat, innovation: float):
    controller.observer.set_state(z_hat, innovation)
    return controller.evaluate(x, ref, advance=False)[0]


@pytest.mark.parametrize(
    "observer_friction",
    [(), (("model", "lugre_lumped_rolling"),)],
    ids=["distributed", "lumped_rolling"],
)
@pytest.mark.parametrize("mismatch", [0.0, 0.05], ids=["converged", "observer_error"])
@pytest.mark.parametrize("kind", ["model", "injection"])
def test_lyapunov_identity_with_the_observer_along_the_flow(
    bench: BenchParameters, trajectories: dict, observer_friction, mismatch: float, kind: str
) -> None:
    """dW/dt = −γ2·f·s̃² − β·z̃² − ε·(γ2·c3·s̃ + ψ·z̃), ε = μ − μ̂; ε = 0 when ẑ = z
    (docs/observer.md)."""
    model = friction_variant("bench", observer_friction)
    gains = BacksteppingGains(slip_gain=40.0, lyapunov_weight=2.0)
    controller = BacksteppingController(
        bench,
        friction_variant("bench", ()),
        gains,
        ObserverSettings(kind, injection_gain=10.0),
        model,
    )
    plant = BenchDynamics(bench, model)
    dyn = SlipDynamics(bench)
    trajectory = trajectories["sinusoid"]
    for t, w1, w2, z_offset in _states_near(trajectory, bench, 4, seed=5):
        s = bench.roller_radius * w2 - bench.tire_radius * w1
        z = (
            np.asarray(model.steady_state(s, w1), dtype=float) * 0.97
        )  # off steady: the bristles are moving
        z_hat = z * (1.0 + mismatch)
        samples = trajectory.sample(np.array([t - FLOW_STEP, t, t + FLOW_STEP]))
        ref = reference_point(samples, 1)
        probe = _law(controller, Measurement(w1, w2, 0.0, t), ref, z_hat, 0.0)
        i = probe.current_reference + z_offset
        x = Measurement(w1, w2, i, t)
        # ν held in the observer: the innovation it would see in continuous time, μ − μ̂
        mu = _plant_rates(plant, i, w1, w2, z, 0.0)[3]
        innovation = mu - probe.estimated_friction if kind == "injection" else 0.0
        out = _law(controller, x, ref, z_hat, innovation)
        assert not out.saturated
        di, dw1, dw2, mu = _plant_rates(plant, i, w1, w2, z, out.voltage)
        controller.observer.set_state(z_hat, innovation)
        z_hat_rate = controller.observer.rate(s, w1)
        values = []
        for sign, index in ((-1.0, 0), (1.0, 2)):
            h = sign * FLOW_STEP
            moved = Measurement(w1 + h * dw1, w2 + h * dw2, i + h * di, t + h)
            values.append(
                _law(
                    controller,
                    moved,
                    reference_point(samples, index),
                    z_hat + h * z_hat_rate,
                    innovation,
                ).lyapunov
            )
        rate = (values[1] - values[0]) / (2.0 * FLOW_STEP)

        epsilon = mu - out.estimated_friction
        delta = 1e-5

        def i_star(d1: float, d2: float) -> float:
            return _law(
                controller,
                Measurement(w1 + d1, w2 + d2, i, t),  # noqa: B023 (called in this iteration)
                ref,  # noqa: B023 (called in this iteration)
                z_hat,  # noqa: B023 (called in this iteration)
                innovation,  # noqa: B023 (called in this iteration)
            ).current_reference

        d_w1 = (i_star(delta, 0.0) - i_star(-delta, 0.0)) / (2.0 * delta)
        d_w2 = (i_star(0.0, delta) - i_star(0.0, -delta)) / (2.0 * delta)
        psi = (
            d_w1 * bench.normal_load * bench.tire_radius / bench.tire_axis_inertia
            - d_w2 * bench.normal_load * bench.roller_radius / bench.roller_inertia
        )
        s_err, z_err = out.slip_velocity_error, out.current_error
        design = controller.lyapunov_rate(s_err, z_err)
        coupling = -epsilon * (2.0 * dyn.friction_gain * s_err + psi * z_err)
        scale = abs(design) + abs(coupling)
        if mismatch == 0.0:
            assert abs(epsilon) < 1e-13
            assert rate == pytest.approx(design, rel=2e-6, abs=1e-9)
        else:
            assert abs(coupling) > 1e-2 * abs(design)  # the observer error's term matters here
            assert rate == pytest.approx(design + coupling, rel=0, abs=2e-6 * scale + 1e-9)


def test_injection_speeds_up_the_lumped_error_as_designed(bench: BenchParameters) -> None:
    """Lumped rolling: de/dt = −[a + L_o·(σ0 − σ1·a)²/σ0²]·e for every L_o (continuous-time limit,
    T → 0)."""
    model = friction_variant("bench", (("model", "lugre_lumped_rolling"),))
    lugre = model.parameters
    s, w1 = -0.3, 60.0
    a = (
        lugre.bristle_stiffness * abs(s) / model.stribeck(s)
        + lugre.rolling_coefficient * bench.tire_radius * w1
    )
    z = float(model.steady_state(s, w1)[0])
    e = 1e-4
    for gain in (0.0, 1.0, 10.0, 100.0):
        observer = FrictionStateObserver(
            bench, model, ObserverSettings("injection", injection_gain=gain)
        )
        nu = (lugre.bristle_stiffness - lugre.bristle_damping * a) * e  # μ − μ̂ for ẑ = z − e
        observer.set_state(z - e, nu)
        z_rate = float(model.state_derivative(np.array([z]), s, w1)[0])
        e_rate = z_rate - float(observer.rate(s, w1)[0])
        expected = (
            -(
                a
                + gain
                * (lugre.bristle_stiffness - lugre.bristle_damping * a) ** 2
                / lugre.bristle_stiffness**2
            )
            * e
        )
        assert e_rate == pytest.approx(expected, rel=1e-9)
    assert (
        math.isfinite(a) and lugre.bristle_damping * a > lugre.bristle_stiffness
    )  # bench: σ1·a > σ0
