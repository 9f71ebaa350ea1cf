"""Bench calibration from the open-loop procedures: the fits recover the true bench (docs/model.md
§1–§2).

Tolerances: noise-free runs 0.1 % on every parameter the procedure excites (the
coast-down's interval-mean equation is exact to the trapezoid rule); through the
default sensors (4096-count encoders, 5 mA current noise) within 3 reported
standard errors — except K_f on `bench`, whose back-EMF (≈ 4 mV in the free-spin
test) is below the current sensor's resolution: the fit reports it as not
determined and the parameter file keeps the nominal value.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tirebench_identification.calibration_fit import (
    CalibrationError,
    calibrate_bench,
    fit_locked_rotor,
    free_spin_response,
    locked_rotor_current,
)
from tirebench_identification.procedures import calibration_procedures
from tirebench_identification.sensors import SensorChain, measure_run
from tirebench_identification.simulated_runs import simulate_procedure

EXCITED = (
    "armature_resistance",
    "armature_inductance",
    "back_emf_constant",
    "torque_constant",
    "tire_viscous_friction",
    "roller_inertia",
    "load_coefficient",
    "roller_viscous_friction",
)


def test_locked_rotor_response_is_the_closed_form():
    time = np.arange(0.0, 0.02, 1e-3)
    voltage = np.full(time.size - 1, 6.0)
    current = locked_rotor_current(time, voltage, 9.57, 0.0201, 0.0)
    np.testing.assert_allclose(
        current, 6.0 / 9.57 * (1.0 - np.exp(-9.57 * time / 0.0201)), rtol=1e-12, atol=1e-15
    )


def test_free_spin_response_matches_an_ode_solver():
    time = np.arange(0.0, 0.5, 1e-3)
    voltage = np.where(time[:-1] < 0.2, 3.0, -1.0)
    r, l_, kf, km, b, j = 9.57, 0.0201, 0.9, 0.92, 1e-3, 0.0073
    i, w = free_spin_response(time, voltage, r, l_, kf, km, b, j, (0.1, 2.0))

    def rhs(t, x):
        v = 3.0 if t < 0.2 else -1.0
        return [(v - r * x[0] - kf * x[1]) / l_, (km * x[0] - b * x[1]) / j]

    reference = np.concatenate(
        [
            solve_ivp(rhs, span, x0, rtol=1e-11, atol=1e-13, t_eval=t_eval).y
            for span, x0, t_eval in (((0.0, 0.2), [0.1, 2.0], time[time <= 0.2]),)
        ],
        axis=1,
    )
    np.testing.assert_allclose(i[: reference.shape[1]], reference[0], rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(w[: reference.shape[1]], reference[1], rtol=1e-7, atol=1e-8)


def test_noise_free_calibration_recovers_the_bench(calibration_runs, calibration_truth, nominal):
    calibration = calibrate_bench(calibration_runs, nominal)
    for name in EXCITED:
        assert calibration.value(name).value == pytest.approx(
            getattr(calibration_truth, name), rel=1e-3
        ), name
    assert calibration.parameters.roller_inertia == pytest.approx(
        calibration_truth.roller_inertia, rel=1e-3
    )


@pytest.fixture(scope="module")
def measured_calibration(calibration_runs, nominal):
    runs = [
        measure_run(run, nominal, SensorChain(seed=31 + k))
        for k, run in enumerate(calibration_runs)
    ]
    return calibrate_bench(runs, nominal)


def test_calibration_uncertainty_covers_the_truth(measured_calibration, calibration_truth):
    for name in EXCITED:
        value = measured_calibration.value(name)
        if name == "back_emf_constant":
            continue
        assert math.isfinite(value.standard_error), name
        assert abs(value.value - getattr(calibration_truth, name)) < 3.0 * value.standard_error, (
            name,
            value,
        )
    for name, limit in (
        ("armature_resistance", 1e-3),
        ("torque_constant", 2e-3),
        ("roller_inertia", 1e-2),
    ):
        value = measured_calibration.value(name)
        assert value.standard_error < limit * value.value, name


def test_an_undetermined_back_emf_constant_keeps_its_nominal_value(measured_calibration, nominal):
    value = measured_calibration.value("back_emf_constant")
    assert not value.standard_error < abs(value.value)  # the data do not determine it on `bench`
    assert measured_calibration.parameters.back_emf_constant == nominal.back_emf_constant
    assert any("K_f" in note and "nominal" in note for note in measured_calibration.notes)


def test_calibration_refuses_runs_it_cannot_use(calibration_runs, nominal, distributed_runs):
    with pytest.raises(CalibrationError, match="two coast_down runs"):
        calibrate_bench([calibration_runs[2], calibration_runs[2]], nominal)
    with pytest.raises(CalibrationError, match="no calibration run"):
        calibrate_bench([distributed_runs["steps"]], nominal)
    moving = calibration_runs[1]  # the free-spin run: the tire turns
    with pytest.raises(CalibrationError, match="the tire turns"):
        fit_locked_rotor(moving, nominal)


def test_geared_calibration_writes_back_the_motor_side_constants(calibration_truth, nominal):
    """n = 2.5: the fits see the tire-axis n·K_f, n·K_m; the set gets K_f, K_m (÷ n)."""
    truth = dataclasses.replace(calibration_truth, gear_ratio=2.5)
    geared_nominal = dataclasses.replace(nominal, gear_ratio=2.5)
    runs = [
        simulate_procedure(truth, procedure, nominal=geared_nominal)
        for name, procedure in calibration_procedures().items()
        if not name.endswith("_24v")
    ]
    calibration = calibrate_bench(runs, geared_nominal)
    for name in EXCITED:
        assert calibration.value(name).value == pytest.approx(getattr(truth, name), rel=1e-3), name
    written = calibration.parameters
    assert written.gear_ratio == 2.5
    assert written.torque_constant == pytest.approx(truth.torque_constant, rel=1e-3)
    assert written.tire_axis_torque_constant == pytest.approx(2.5 * truth.torque_constant, rel=1e-3)
