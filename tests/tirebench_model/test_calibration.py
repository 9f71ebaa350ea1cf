"""Sensor calibration and the ADC/encoder models that use it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tirebench_model.calibration import (
    LinearCalibration,
    fit_linear_calibration,
    zero_offset,
)
from tirebench_model.sensor_models import (
    AnalogSensorModel,
    EncoderModel,
    default_current_sensor,
)


def test_value_and_raw_are_inverse() -> None:
    calibration = LinearCalibration(gain=10 / 4096, offset=2048, unit="A")
    assert calibration.to_value(2048) == 0.0
    assert calibration.to_value(2048 + 4096 / 10) == pytest.approx(1.0)
    raw = np.array([0.0, 100.5, 4095.0])
    np.testing.assert_allclose(calibration.to_raw(calibration.to_value(raw)), raw)


def test_fit_recovers_gain_and_offset_like_the_normal_equations() -> None:
    rng = np.random.default_rng(8)
    true = LinearCalibration(gain=-2.5e-3, offset=2011.0)
    raw = rng.integers(200, 3900, 50).astype(float)
    reference = true.to_value(raw) + rng.normal(0, 1e-3, raw.size)
    fit = fit_linear_calibration(raw, reference, unit="A")
    # Independent: the 2x2 normal equations of value = a·raw + b.
    design = np.column_stack([raw, np.ones_like(raw)])
    a, b = np.linalg.solve(design.T @ design, design.T @ reference)
    assert fit.calibration.gain == pytest.approx(a, rel=1e-12)
    assert fit.calibration.offset == pytest.approx(-b / a, rel=1e-9)
    assert fit.calibration.gain == pytest.approx(true.gain, rel=1e-3)
    assert fit.calibration.offset == pytest.approx(true.offset, abs=1.0)
    assert fit.residual_rms == pytest.approx(1e-3, rel=0.3) and fit.points == 50


def test_zero_offset_is_the_mean_reading_at_zero() -> None:
    sensor = default_current_sensor(noise=0.01)
    rng = np.random.default_rng(9)
    readings = [sensor.raw(0.0, rng) for _ in range(4000)]
    # Noise of 4 counts RMS dithers the rounding: the mean converges on the true offset.
    assert zero_offset(readings) == pytest.approx(2048.0, abs=0.2)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: LinearCalibration(0.0, 0.0), "non-zero"),
        (lambda: LinearCalibration(math.nan, 0.0), "finite"),
        (lambda: LinearCalibration(1.0, math.inf), "offset"),
        (lambda: zero_offset([]), "at least one"),
        (lambda: fit_linear_calibration([1, 1, 1], [0, 1, 2]), "two or more distinct"),
        (lambda: fit_linear_calibration([1, 2], [0, 1, 2]), "2 raw readings but 3"),
        (lambda: fit_linear_calibration([1, 2, 3], [5, 5, 5]), "zero gain"),
    ],
)
def test_bad_calibration_input_is_refused(call, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()


def test_adc_rounds_and_clips_to_its_range() -> None:
    sensor = AnalogSensorModel(LinearCalibration(0.01, 100.0), noise=0.0, raw_min=0, raw_max=1023)
    rng = np.random.default_rng(0)
    assert sensor.raw(0.0, rng) == 100
    assert sensor.raw(0.014, rng) == 101  # 101.4 rounds down
    assert sensor.raw(100.0, rng) == 1023 and sensor.raw(-100.0, rng) == 0
    assert sensor.value_range == pytest.approx((-1.0, 9.23))


def test_encoder_counts_floor_the_angle_and_wrap() -> None:
    encoder = EncoderModel(4096)
    rng = np.random.default_rng(0)
    assert encoder.count(0.0, rng) == 0
    assert encoder.count(2 * math.pi * 1.5, rng) == 6144
    assert encoder.count(-1e-9, rng) == 2**32 - 1  # just below zero: count −1, wrapped
    with pytest.raises(ValueError, match="counts_per_revolution"):
        EncoderModel(0)
