"""The backstepping law of docs/model.md §5 checked against independent derivations.

The plant here is the bench of §2 with μ = μ̂ (the controller's own
steady-state map; ``BenchDynamics(stateless_friction=True)``), evaluated at
random states near each maneuver's reference.  dW/dt is obtained by a
central difference of W(t, x) along the plant's flow — W re-evaluated by the
controller at t ± h, x ± h·ẋ with the reference re-sampled at t ± h — so it
does not use the controller's own di*/dt.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tirebench_control.backstepping import BacksteppingController
from tirebench_control.gains import BacksteppingGains
from tirebench_control.signals import Measurement, reference_point
from tirebench_control.slip_dynamics import SlipDynamics
from tirebench_model.dynamics import BenchDynamics
from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import BenchParameters
from tirebench_model.roller_load import roller_load_torque_derivatives
from tirebench_trajectory.reference_trajectory import ReferenceTrajectory

#: The four speed-commanded maneuvers of the `bench` set (docs/model.md §4); conftest builds them.
BENCH_MANEUVERS = ("constant", "ramp", "sinusoid", "braking_ramp")

#: Time step of the central differences along the flow [s].
FLOW_STEP = 2e-6


def _random_states(
    trajectory: ReferenceTrajectory, controller: BacksteppingController, count: int, seed: int
) -> list[tuple[float, Measurement]]:
    """(t, state) with s̃ ∈ ±0.05 m/s, z̃ ∈ ±0.1 A, ω̃2 ∈ ±0.5 rad/s, away from s_d = 0."""
    rng = np.random.default_rng(seed)
    params = controller.params
    out = []
    while len(out) < count:
        t = float(rng.uniform(0.2, trajectory.duration - 0.2))
        ref = reference_point(trajectory.sample(np.array([t])), 0)
        if abs(ref.slip_velocity) < 0.08:
            continue  # the map is only C¹ at s = 0 (docs/model.md §4): keep s and s_d on one side
        w2 = ref.roller_speed + rng.uniform(-0.5, 0.5)
        s = ref.slip_velocity + rng.uniform(-0.05, 0.05)
        w1 = (params.roller_radius * w2 - s) / params.tire_radius
        probe = controller.compute(Measurement(w1, w2, 0.0), ref)
        i = probe.current_reference + rng.uniform(-0.1, 0.1)
        if abs(probe.slip_reference) < 0.08 or math.copysign(1.0, s) != math.copysign(
            1.0, probe.slip_reference
        ):
            continue
        out.append((t, Measurement(w1, w2, i, t)))
    return out


def _flow_derivative(
    trajectory: ReferenceTrajectory,
    controller: BacksteppingController,
    dynamics: BenchDynamics,
    t: float,
    x: Measurement,
    quantity: str,
) -> tuple[float, float, object]:
    """(d quantity/dt by central difference along the plant flow, ẋ's voltage, output at x)."""
    samples = trajectory.sample(np.array([t - FLOW_STEP, t, t + FLOW_STEP]))
    out = controller.compute(x, reference_point(samples, 1))
    assert not out.saturated
    di, dw1, dw2, _, _ = dynamics.derivatives(
        x.current, x.tire_speed, x.roller_speed, 0.0, out.voltage, 0.0
    )
    values = []
    for sign, index in ((-1.0, 0), (1.0, 2)):
        h = sign * FLOW_STEP
        moved = Measurement(
            x.tire_speed + h * dw1, x.roller_speed + h * dw2, x.current + h * di, t + h
        )
        values.append(getattr(controller.compute(moved, reference_point(samples, index)), quantity))
    return (values[1] - values[0]) / (2.0 * FLOW_STEP), out.voltage, out


@pytest.mark.parametrize("maneuver", BENCH_MANEUVERS)
@pytest.mark.parametrize("roller_speed_gain", [0.0, 3.0])
def test_lyapunov_identity_along_the_plant_flow(
    bench: BenchParameters,
    bench_map: FrictionModel,
    trajectories: dict,
    maneuver: str,
    roller_speed_gain: float,
) -> None:
    """μ = μ̂, no clipping: dW/dt = −γ2·f·s̃² − β·z̃² (docs/model.md §5), also with the k_ω
    reference.
    """
    gains = BacksteppingGains(
        roller_speed_gain=roller_speed_gain, lyapunov_weight=2.0, slip_gain=40.0
    )
    controller = BacksteppingController(bench, bench_map, gains)
    dynamics = BenchDynamics(bench, bench_map, stateless_friction=True)
    trajectory = trajectories[maneuver]
    for t, x in _random_states(trajectory, controller, 6, seed=hash(maneuver) % 1000):
        rate, _, out = _flow_derivative(trajectory, controller, dynamics, t, x, "lyapunov")
        design = controller.lyapunov_rate(out.slip_velocity_error, out.current_error)
        assert design < 0.0
        assert rate == pytest.approx(design, rel=2e-6, abs=1e-9), (t, x)


def test_thesis_form_lacks_exactly_the_cross_term(
    bench: BenchParameters, bench_map: FrictionModel, trajectories: dict
) -> None:
    """thesis_form: dW/dt = −γ2·f·s̃² − β·z̃² − γ2·c7·s̃·z̃ (the term (4.53) fails to cancel)."""
    controller = BacksteppingController(bench, bench_map, BacksteppingGains(thesis_form=True))
    dynamics = BenchDynamics(bench, bench_map, stateless_friction=True)
    c7 = SlipDynamics(bench).current_gain
    trajectory = trajectories["sinusoid"]
    for t, x in _random_states(trajectory, controller, 6, seed=7):
        rate, _, out = _flow_derivative(trajectory, controller, dynamics, t, x, "lyapunov")
        s_err, z_err = out.slip_velocity_error, out.current_error
        cross = -c7 * s_err * z_err
        assert abs(cross) > 1e-3 * abs(controller.lyapunov_rate(s_err, z_err))
        assert rate == pytest.approx(
            controller.lyapunov_rate(s_err, z_err) + cross, rel=2e-6, abs=1e-9
        )


@pytest.mark.parametrize("roller_speed_gain", [0.0, 3.0])
def test_current_reference_rate_is_the_time_derivative_of_i_star(
    bench: BenchParameters, bench_map: FrictionModel, trajectories: dict, roller_speed_gain: float
) -> None:
    """di*/dt from the chain rule equals d/dt of i* along the (μ = μ̂) plant flow."""
    controller = BacksteppingController(
        bench, bench_map, BacksteppingGains(roller_speed_gain=roller_speed_gain)
    )
    dynamics = BenchDynamics(bench, bench_map, stateless_friction=True)
    trajectory = trajectories["ramp"]
    for t, x in _random_states(trajectory, controller, 6, seed=11):
        rate, _, out = _flow_derivative(trajectory, controller, dynamics, t, x, "current_reference")
        assert rate == pytest.approx(out.current_reference_rate, rel=2e-6, abs=1e-6)


def test_closed_form_errors_dynamics(
    bench: BenchParameters, bench_map: FrictionModel, trajectories: dict
) -> None:
    """With μ = μ̂: ds̃/dt = −f·s̃ − c7·z̃ and dz̃/dt = −β·z̃ + γ2·c7·s̃ (the two steps of §5)."""
    gains = BacksteppingGains(slip_gain=30.0, current_gain=300.0, lyapunov_weight=0.5)
    controller = BacksteppingController(bench, bench_map, gains)
    dynamics = BenchDynamics(bench, bench_map, stateless_friction=True)
    c7 = SlipDynamics(bench).current_gain
    trajectory = trajectories["braking_ramp"]
    for t, x in _random_states(trajectory, controller, 5, seed=3):
        slip_rate, _, out = _flow_derivative(
            trajectory, controller, dynamics, t, x, "slip_velocity_error"
        )
        current_rate, _, _ = _flow_derivative(
            trajectory, controller, dynamics, t, x, "current_error"
        )
        s_err, z_err = out.slip_velocity_error, out.current_error
        assert slip_rate == pytest.approx(-30.0 * s_err - c7 * z_err, rel=2e-6, abs=1e-7)
        assert current_rate == pytest.approx(-300.0 * z_err + 0.5 * c7 * s_err, rel=2e-6, abs=1e-5)


@pytest.mark.parametrize("maneuver", BENCH_MANEUVERS)
def test_on_the_reference_the_law_returns_the_feedforward(
    bench: BenchParameters, bench_map: FrictionModel, references: dict, maneuver: str
) -> None:
    """At the reference state, i* = i_ad and V = V_ed of the inverse model (docs/model.md §4 vs §5).

    Two independent routes to the same numbers: the trajectory library's
    (4.22)–(4.25) and the law's (4.44), (4.53) with its model-predicted di*/dt.
    """
    controller = BacksteppingController(bench, bench_map)
    ref = references[maneuver]
    for k in range(0, len(ref), 977):
        point = reference_point(ref, k)
        out = controller.compute(
            Measurement(point.tire_speed, point.roller_speed, point.current), point
        )
        assert out.slip_velocity_error == pytest.approx(0.0, abs=1e-12)
        assert out.current_reference == pytest.approx(point.current, rel=1e-10, abs=1e-12)
        assert out.voltage == pytest.approx(point.voltage, rel=1e-9, abs=1e-9)
        assert out.current_reference_rate == pytest.approx(point.current_rate, rel=1e-7, abs=1e-8)
        assert out.lyapunov == pytest.approx(0.0, abs=1e-24)


def test_cruise_current_matches_the_thesis(
    bench: BenchParameters, bench_map: FrictionModel, references: dict
) -> None:
    """Thesis ch. 5: i* ≈ 0.752 A in steady state at 8 m/s.

    `bench` gives 0.7512 A (docs/model.md §6).
    """
    point = reference_point(references["constant"], 5000)
    out = BacksteppingController(bench, bench_map).compute(
        Measurement(point.tire_speed, point.roller_speed, point.current), point
    )
    assert out.current_reference == pytest.approx(0.7512, abs=5e-4)
    # Closed form at steady cruise: K_m·i = −μ_d·F_n·R1 with μ_d = −C_ax·v²/F_n (4.17).
    v = 8.0
    assert out.current_reference == pytest.approx(
        bench.load_coefficient * v * v * bench.tire_radius / bench.torque_constant, rel=1e-9
    )


def test_slip_dynamics_coefficients(bench: BenchParameters) -> None:
    """c3, c7 and ℓ(ω2) with I1 = I1 + J_m (docs/model.md §5), against the plant's load module."""
    dyn = SlipDynamics(bench)
    i1 = bench.tire_inertia + bench.motor_inertia
    assert dyn.friction_gain == pytest.approx(
        bench.normal_load * (0.36**2 / 0.389 + 0.12**2 / i1), rel=1e-14
    )
    assert dyn.current_gain == pytest.approx(0.12 * 0.92 / i1, rel=1e-14)
    for w2 in (1.5, 22.2, -7.0):
        load = roller_load_torque_derivatives(bench, w2)
        got = dyn.load_per_inertia(w2)
        expected = (load.torque, load.d_roller_speed, load.d2_roller_speed)
        for a, b in zip(got, expected, strict=True):
            assert a == pytest.approx(float(b) / bench.roller_inertia, rel=1e-13)


def test_saturation_is_reported_and_clipped(
    bench: BenchParameters, bench_map: FrictionModel, references: dict
) -> None:
    """A command beyond the limit is clipped to ±limit and flagged; a non-finite one becomes 0 V."""
    point = reference_point(references["constant"], 0)
    on_reference = Measurement(point.tire_speed, point.roller_speed, point.current)
    free = BacksteppingController(bench, bench_map).compute(on_reference, point)
    assert not free.saturated and free.voltage == free.voltage_unsaturated == pytest.approx(
        point.voltage
    )
    limited = BacksteppingController(bench, bench_map, BacksteppingGains(voltage_limit=5.0))
    out = limited.compute(on_reference, point)
    assert (
        out.voltage_unsaturated == pytest.approx(point.voltage)
        and out.voltage == 5.0
        and out.saturated
    )
    # z̃ = +40 A: V = V_ed − (L·β − R)·z̃ ≈ 7.2 − 0.48·40 V.
    out = limited.compute(
        Measurement(point.tire_speed, point.roller_speed, point.current + 40.0), point
    )
    assert out.voltage_unsaturated < -5.0 and out.voltage == -5.0 and out.saturated
    out = limited.compute(Measurement(point.tire_speed, point.roller_speed, math.nan), point)
    assert out.voltage == 0.0 and out.saturated


def test_roller_speed_feedback_reference_solves_the_shifted_demand(
    bench: BenchParameters, bench_map: FrictionModel, references: dict
) -> None:
    """s_ref is the stable-branch root of μ̂_ss(s, ω2d) = μ_d + k_ω·I2·ω̃2/(F_n·R2); k_ω = 0 gives
    s_d."""
    point = reference_point(references["constant"], 100)
    w2 = point.roller_speed + 0.4
    w1 = (bench.roller_radius * w2 - point.slip_velocity) / bench.tire_radius
    thesis = BacksteppingController(bench, bench_map).compute(Measurement(w1, w2, 0.7), point)
    assert thesis.slip_reference == point.slip_velocity
    k_omega = 4.0
    out = BacksteppingController(
        bench, bench_map, BacksteppingGains(roller_speed_gain=k_omega)
    ).compute(Measurement(w1, w2, 0.7), point)
    target = point.friction_coefficient + k_omega * bench.roller_inertia * 0.4 / (
        bench.normal_load * bench.roller_radius
    )
    assert float(bench_map.steady_map(out.slip_reference, point.roller_speed)) == pytest.approx(
        target, abs=1e-12
    )
    # Faster roller than wanted → less traction → slip reference nearer zero (μ_ref > μ_d, μ_d < 0).
    assert point.slip_velocity < out.slip_reference < 0.0


def test_slip_reference_beyond_the_peak_is_held_at_the_peak(
    bench: BenchParameters, bench_map: FrictionModel, references: dict
) -> None:
    """A demand beyond the map's peak has no root: s_ref = s_peak, zero derivatives."""
    point = reference_point(references["constant"], 0)
    controller = BacksteppingController(bench, bench_map, BacksteppingGains(roller_speed_gain=50.0))
    w2 = point.roller_speed - 30.0  # ω̃2 < 0 asks for far more traction than the map offers
    w1 = (bench.roller_radius * w2 - point.slip_velocity) / bench.tire_radius
    _, terms = controller.evaluate(Measurement(w1, w2, 0.7), point)
    peak = bench_map.peak(point.roller_speed, -1)
    assert terms.slip_reference.at_peak
    assert terms.slip_reference.slip_velocity == pytest.approx(peak.slip_velocity, rel=1e-9)
    assert terms.slip_reference.slip_velocity_rate == 0.0


def test_reference_accepts_messages_and_rows(
    bench: BenchParameters, bench_map: FrictionModel, references: dict
) -> None:
    """The controller takes a ReferencePoint, a row mapping or a message-like object alike."""
    ref = references["ramp"]
    point = reference_point(ref, 2000)
    row = ref.row(2000)
    message = type("Reference", (), {k: v for k, v in row.items() if k != "time"})()
    x = Measurement(point.tire_speed * 1.001, point.roller_speed, point.current)
    controller = BacksteppingController(bench, bench_map)
    a = controller.compute(x, point)
    b = controller.compute(x, reference_point(row))
    c = controller.compute(x, reference_point(message, time=point.time))
    assert a == b == c
    with pytest.raises(ValueError, match="missing field 'time'"):
        reference_point(message)
    with pytest.raises(ValueError, match="slip_velocity"):
        reference_point({**row, "slip_velocity": None})
