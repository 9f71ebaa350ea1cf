"""The simulated plant's published sensors (tirebench_model.published_sensors).

Off by default (the exact state, bit for bit); with sensors, the statistics of
what is published are checked against the models' own numbers: the ADC step
(10 A / 4096), the noise RMS, the bias, the encoder speed estimate's error
bound from its resolution, and the seed's reproducibility.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tirebench_model.parameters import (
    ParameterError,
    load_parameter_set,
    parameters_from_mapping,
    parameters_to_mapping,
)
from tirebench_model.published_sensors import PublishedSensors, SensorNoise

PERIOD = 1e-3


def _series(
    sensors: PublishedSensors, steps: int, omega1: float, omega2: float, i: float, mu: float
):
    sensors.reset()
    return np.array(
        [dataclasses.astuple(sensors.measure(k, omega1, omega2, i, mu)) for k in range(steps)]
    )


def test_the_shipped_sets_publish_the_exact_state() -> None:
    params = load_parameter_set("bench")
    noise = SensorNoise.from_parameters(params)
    assert not noise.enabled
    sensors = PublishedSensors(noise, PERIOD)
    sensors.reset()
    values = (66.7, 22.9, 0.815, -0.31)
    assert dataclasses.astuple(sensors.measure(0, *values)) == values
    assert dataclasses.astuple(sensors.measure(1, *values)) == values


def test_current_noise_and_bias_through_the_adc() -> None:
    noise = SensorNoise(current_noise=0.01, current_bias=0.05, seed=3)
    samples = _series(PublishedSensors(noise, PERIOD), 20000, 10.0, 3.0, 1.0, 0.2)
    current = samples[:, 2]
    step = 10.0 / 4096.0  # the Hall sensor's ADC (hardware.sensor_models.default_current_sensor)
    assert np.allclose(np.round((current + 5.0) / step) * step - 5.0, current, atol=1e-9)
    assert abs(current.mean() - 1.05) < 3 * 0.01 / math.sqrt(current.size) + step / 2
    expected = math.hypot(0.01, step / math.sqrt(12.0))  # white noise + quantisation
    assert abs(current.std() / expected - 1.0) < 0.05
    # the other channels untouched (no encoders, no μ noise)
    assert np.all(samples[:, 0] == 10.0) and np.all(samples[:, 3] == 0.2)


def test_encoder_speeds_are_quantised_estimates_of_the_true_speed() -> None:
    noise = SensorNoise(encoder_counts=4096, seed=1)
    omega1, omega2 = 66.7, 22.9
    samples = _series(PublishedSensors(noise, PERIOD), 3000, omega1, omega2, 0.8, 0.1)
    assert samples[0, 0] == omega1 and samples[0, 1] == omega2  # the reset state
    settled = samples[500:]
    resolution = 2 * math.pi / 4096 / PERIOD  # one count per period [rad/s]
    for column, truth in ((0, omega1), (1, omega2)):
        error = settled[:, column] - truth
        assert abs(error.mean()) < 0.01 * resolution  # unbiased
        assert 0.0 < error.std() < resolution  # noisy, but well within one count per period
    assert np.all(settled[:, 2] == 0.8)


def test_the_seed_reproduces_a_run_and_a_republished_step_reads_the_same() -> None:
    noise = SensorNoise(encoder_counts=2048, current_noise=0.005, friction_noise=0.01, seed=7)
    sensors = PublishedSensors(noise, PERIOD)
    first = _series(sensors, 200, 50.0, 17.0, 0.5, 0.3)
    again = _series(sensors, 200, 50.0, 17.0, 0.5, 0.3)  # after a reset: the same numbers
    np.testing.assert_array_equal(first, again)
    other = _series(
        PublishedSensors(dataclasses.replace(noise, seed=8), PERIOD), 200, 50.0, 17.0, 0.5, 0.3
    )
    assert not np.array_equal(first, other)
    sensors.reset()
    a = sensors.measure(0, 50.0, 17.0, 0.5, 0.3)
    assert sensors.measure(0, 50.0, 17.0, 0.5, 0.3) == a


def test_sensor_keys_in_a_parameter_set_are_validated() -> None:
    mapping = parameters_to_mapping(load_parameter_set("bench"))
    mapping.update(sensor_encoder_counts=4096, sensor_current_noise=0.005, sensor_seed=11)
    params = parameters_from_mapping(mapping)
    noise = SensorNoise.from_parameters(params)
    assert noise == SensorNoise(encoder_counts=4096, current_noise=0.005, seed=11)
    for key, bad in (
        ("sensor_encoder_counts", 10.5),
        ("sensor_current_noise", -0.1),
        ("sensor_friction_noise", 2.0),
    ):
        with pytest.raises(ParameterError, match=key):
            parameters_from_mapping({**mapping, key: bad})
