"""Gain validation, construction from ROS-style parameters, and the input guard."""

from __future__ import annotations

import dataclasses
import math

import pytest

from tirebench_control.backstepping import BacksteppingController
from tirebench_control.controller_factory import build_controller
from tirebench_control.gains import BacksteppingGains, GainError, PIGains, gains_from_mapping
from tirebench_control.input_guard import GuardedController
from tirebench_control.pi_baseline import CascadedPIController
from tirebench_control.signals import Measurement, interpolate_reference, reference_point
from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import BenchParameters


@pytest.mark.parametrize(
    ("field", "value", "expected"),
    [
        (
            "slip_gain",
            0.0,
            r"'slip_gain' \(f\) = 0.0 is outside its allowed range: a finite number in "
            r"\(0, 1e\+06\] 1/s",
        ),
        ("slip_gain", 1e308, r"'slip_gain' \(f\) = 1e\+308 is outside its allowed range"),
        ("current_gain", -5.0, r"'current_gain' \(β\)"),
        ("lyapunov_weight", math.nan, r"'lyapunov_weight' \(γ2\) = nan"),
        ("roller_speed_gain", -1.0, r"'roller_speed_gain' \(k_ω\) = -1.0 .* \[0, 1e\+06\]"),
        ("slip_gain", "50", r"'slip_gain' \(f\) must be a finite number .* got str '50'"),
        ("voltage_limit", 0.0, r"'voltage_limit'"),
        ("thesis_form", "yes", r"'thesis_form' must be true or false"),
    ],
)
def test_backstepping_gains_are_validated(field: str, value: object, expected: str) -> None:
    with pytest.raises(GainError, match=expected):
        BacksteppingGains(**{field: value})


def test_every_bad_gain_is_named_at_once() -> None:
    with pytest.raises(GainError) as error:
        PIGains(slip_bandwidth=-1.0, control_period=0.0, current_bandwidth=math.inf)
    assert len(error.value.problems) == 3


def test_gains_from_ros_parameters(bench: BenchParameters, bench_map: FrictionModel) -> None:
    kind, gains = gains_from_mapping(
        {
            "controller.type": "backstepping",
            "controller.slip_gain": 40.0,
            "controller.thesis_form": True,
        }
    )
    assert kind == "backstepping" and gains == BacksteppingGains(slip_gain=40.0, thesis_form=True)
    kind, gains = gains_from_mapping({"type": "pi", "current_bandwidth": 300.0})
    assert kind == "pi" and gains == PIGains(current_bandwidth=300.0)
    with pytest.raises(
        GainError,
        match=r"unknown gain 'slip_gian' for controller type 'backstepping' \(allowed: slip_gain",
    ):
        gains_from_mapping({"slip_gian": 1.0})
    with pytest.raises(GainError, match=r"'type' = 'lqr' is not one of \('backstepping', 'pi'\)"):
        gains_from_mapping({"type": "lqr"})
    controller = build_controller("pi", bench, bench_map, {"control_period": 5e-4})
    assert isinstance(controller, CascadedPIController) and controller.control_period == 5e-4
    controller = build_controller("backstepping", bench, bench_map, {"roller_speed_gain": 2.0})
    assert (
        isinstance(controller, BacksteppingController) and controller.gains.roller_speed_gain == 2.0
    )
    controller = build_controller("thesis_form", bench, bench_map, {})
    assert controller.gains.thesis_form
    with pytest.raises(GainError, match="unknown gain 'slip_gain' for controller type 'pi'"):
        build_controller("pi", bench, bench_map, {"slip_gain": 50.0})


def test_from_parameters_constructors_validate(
    bench: BenchParameters, bench_map: FrictionModel
) -> None:
    with pytest.raises(GainError, match="current_gain"):
        BacksteppingController.from_parameters(bench, bench_map, current_gain=0.0)
    with pytest.raises(GainError, match="slip_integral_ratio"):
        CascadedPIController.from_parameters(bench, slip_integral_ratio=-0.1)


@pytest.fixture
def point(references: dict):  # noqa: ANN201
    return reference_point(references["constant"], 10)


def _on_reference(point, time: float = 0.01) -> Measurement:  # noqa: ANN001
    return Measurement(point.tire_speed, point.roller_speed, point.current, time)


def test_guard_passes_good_lockstep_inputs(
    bench: BenchParameters, bench_map: FrictionModel, point
) -> None:  # noqa: ANN001
    guard = GuardedController(BacksteppingController(bench, bench_map), lockstep=True)
    result = guard.compute(_on_reference(point), 10, point, 10)
    assert result.fault is None and result.output.voltage == pytest.approx(point.voltage)


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("nan_state", "non-finite state"),
        ("inf_reference", "non-finite reference: slip_velocity"),
        ("stale_reference", "stale reference: reference step 9 for state step 10"),
        ("missing_reference", "no reference received for state step 10"),
        ("repeated_step", "out-of-order state: step 10 after step 10"),
        ("older_step", "out-of-order state: step 8 after step 10"),
    ],
)
def test_guard_rejects_bad_lockstep_inputs(
    bench: BenchParameters,
    bench_map: FrictionModel,
    point,
    case: str,
    message: str,  # noqa: ANN001
) -> None:
    """A NaN, stale or out-of-order input gives zero volts and a diagnostic (issue 5)."""
    guard = GuardedController(BacksteppingController(bench, bench_map), lockstep=True)
    state, step, ref, ref_step = _on_reference(point), 10, point, 10
    if case in ("repeated_step", "older_step"):
        assert guard.compute(state, 10, point, 10).fault is None
        step = ref_step = 10 if case == "repeated_step" else 8
    elif case == "nan_state":
        state = dataclasses.replace(state, current=math.nan)
    elif case == "inf_reference":
        ref = dataclasses.replace(point, slip_velocity=math.inf)
    elif case == "stale_reference":
        ref_step = 9
    elif case == "missing_reference":
        ref = None
    result = guard.compute(state, step, ref, ref_step)
    assert result.output.voltage == 0.0 and not result.output.saturated
    assert result.input_fault and message in result.fault
    assert math.isnan(result.output.lyapunov)


def test_guard_real_time_staleness(bench: BenchParameters, bench_map: FrictionModel, point) -> None:  # noqa: ANN001
    guard = GuardedController(
        BacksteppingController(bench, bench_map), lockstep=False, max_age=0.005
    )
    ref = dataclasses.replace(point, time=1.0)
    assert guard.compute(_on_reference(point, 1.0), 1, ref, now=1.002).fault is None
    late_state = guard.compute(_on_reference(point, 1.001), 2, ref, now=1.0071)
    assert late_state.output.voltage == 0.0 and "stale state" in late_state.fault
    old_reference = guard.compute(_on_reference(point, 1.007), 3, ref, now=1.0071)
    assert old_reference.output.voltage == 0.0 and "stale reference" in old_reference.fault
    backwards = guard.compute(_on_reference(point, 0.5), 4, ref, now=1.0)
    assert "out-of-order state: time" in backwards.fault
    assert guard.faults == 3


def test_rejected_input_does_not_move_the_pi_integrators(bench: BenchParameters, point) -> None:  # noqa: ANN001
    pi = CascadedPIController(bench)
    guard = GuardedController(pi)
    off = Measurement(point.tire_speed * 0.99, point.roller_speed, point.current, 0.0)
    assert guard.compute(off, 0, point, 0).fault is None
    before = (pi.slip_integrator, pi.current_integrator)
    assert before != (0.0, 0.0)
    assert guard.compute(off, 1, point, 0).fault is not None
    assert (pi.slip_integrator, pi.current_integrator) == before


def test_reference_interpolation_is_linear_in_time(references: dict) -> None:
    ref = references["sinusoid"]
    a, b = reference_point(ref, 100), reference_point(ref, 101)
    mid = interpolate_reference(a, b, 0.5 * (a.time + b.time))
    assert mid.roller_surface_speed == pytest.approx(
        0.5 * (a.roller_surface_speed + b.roller_surface_speed), rel=1e-15
    )
    # The reference is smooth: the midpoint is within O(T²) of the true sample.
    with pytest.raises(ValueError, match="outside the reference samples"):
        interpolate_reference(a, b, b.time + 1e-3)
    with pytest.raises(ValueError, match="out of order"):
        interpolate_reference(b, a, a.time)
