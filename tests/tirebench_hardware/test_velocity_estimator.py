"""Counts → speeds: noise gains against Monte Carlo, tracking, wrap-around, and the documented slip
resolution."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from tirebench_model.parameters import load_parameter_set
from tirebench_model.sensor_models import EncoderModel
from tirebench_model.velocity_estimator import (
    FiniteDifferenceEstimator,
    KalmanTrackingEstimator,
    kalman_gains,
    make_velocity_estimator,
    quantisation_angle_noise,
    single_period_slip_quantum,
    slip_noise,
)

DOC = Path(__file__).resolve().parents[2] / "docs" / "hardware_protocol.md"
T = 1e-3


@pytest.fixture(scope="module")
def bench():
    return load_parameter_set("bench")


def _impulse_noise_gain(estimator, counts: np.ndarray) -> float:
    """Noise gain by feeding white noise and measuring the output's standard deviation."""
    raw = np.asarray(counts)
    speeds = np.empty(raw.size)
    estimator.reset(int(raw[0]))
    for k in range(1, raw.size):
        speeds[k] = estimator.update(int(raw[k]))
    return speeds


def test_kalman_gain_is_the_riccati_solution_of_the_constant_acceleration_model() -> None:
    # Independent check: iterate the Riccati recursion to convergence in plain SI units.
    bandwidth, r = 150.0, 1.0 / 12.0
    gains = kalman_gains(T, bandwidth, r)
    f = np.array([[1, T, T * T / 2], [0, 1, T], [0, 0, 1]])
    q = gains.jerk_density * np.array(
        [[T**5 / 20, T**4 / 8, T**3 / 6], [T**4 / 8, T**3 / 3, T**2 / 2], [T**3 / 6, T**2 / 2, T]]
    )
    p = np.eye(3) * 1e6
    for _ in range(2000):
        p_prior = f @ p @ f.T + q
        k = p_prior[:, 0] / (p_prior[0, 0] + r)
        p = (np.eye(3) - np.outer(k, [1, 0, 0])) @ p_prior
    np.testing.assert_allclose(gains.gain, k, rtol=1e-6)
    # The bandwidth parameterisation: S = ω_b⁶·R·T.
    assert gains.jerk_density == pytest.approx(bandwidth**6 * r * T)


@pytest.mark.parametrize(
    "make",
    [
        lambda: KalmanTrackingEstimator(2**20, T, bandwidth=150.0),
        lambda: FiniteDifferenceEstimator(2**20, T, window=8),
    ],
    ids=["kalman", "difference"],
)
def test_noise_gain_matches_monte_carlo_on_white_angle_noise(make) -> None:
    # Large N: the counts are a still shaft plus white noise of σ = 50 counts, quantised to
    # integers.
    estimator = make()
    rng = np.random.default_rng(5)
    sigma_counts = 50.0
    counts = np.round(1_000_000 + rng.normal(0.0, sigma_counts, 40_000)).astype(np.int64)
    speeds = _impulse_noise_gain(estimator, counts)[2000:]
    sigma_theta = (
        math.sqrt(sigma_counts**2 + 1 / 12) * 2 * math.pi / estimator.counts_per_revolution
    )
    assert np.std(speeds) == pytest.approx(estimator.noise_gain * sigma_theta, rel=0.03)


def test_difference_noise_gain_is_root_two_over_the_window() -> None:
    assert FiniteDifferenceEstimator(4096, T, window=8).noise_gain == pytest.approx(
        math.sqrt(2) / 8e-3
    )


def test_kalman_tracks_a_constant_acceleration_without_bias() -> None:
    # θ(t) = ω0·t + ½·α·t² at a resolution where quantisation is negligible (2^31 counts/rev).
    n = 2**31
    estimator = KalmanTrackingEstimator(n, T, bandwidth=150.0)
    omega0, alpha = 40.0, 25.0
    t = np.arange(3000) * T
    counts = (
        np.floor((omega0 * t + 0.5 * alpha * t**2) * n / (2 * math.pi)).astype(np.int64) % 2**32
    )
    estimator.reset(int(counts[0]), omega0)
    for k in range(1, t.size):
        estimator.update(int(counts[k]))
    assert estimator.speed == pytest.approx(omega0 + alpha * t[-1], abs=1e-4)
    assert estimator.acceleration == pytest.approx(alpha, abs=1e-2)


def test_difference_lags_a_ramp_by_half_its_window() -> None:
    n = 2**31
    estimator = FiniteDifferenceEstimator(n, T, window=10)
    alpha = 25.0
    t = np.arange(200) * T
    counts = np.floor(0.5 * alpha * t**2 * n / (2 * math.pi)).astype(np.int64) % 2**32
    estimator.reset(int(counts[0]))
    for k in range(1, t.size):
        estimator.update(int(counts[k]))
    assert estimator.speed == pytest.approx(alpha * (t[-1] - 10 * T / 2), abs=1e-4)
    assert estimator.acceleration == pytest.approx(alpha, rel=1e-3)


@pytest.mark.parametrize("kind", ["kalman", "difference"])
def test_counts_wrap_at_two_to_the_32_and_gaps_are_bridged(kind: str) -> None:
    n = 4096
    estimator = make_velocity_estimator(kind, n, T, bandwidth=100.0, window=4)
    speed = 66.0  # rad/s, ≈ 43 counts per period
    start = 2**32 - 20_000
    angle = lambda k: speed * k * T  # noqa: E731
    estimator.reset(start % 2**32, speed)
    k = 0
    while k < 1500:
        step = 3 if 700 <= k < 760 else 1  # 20 gaps of two lost samples each
        k += step
        estimator.update((start + math.floor(angle(k) * n / (2 * math.pi))) % 2**32, samples=step)
    assert estimator.speed == pytest.approx(speed, abs=0.2)


def _steady_slip_errors(
    bench,
    speed: float,
    n: int,
    rng: np.random.Generator,
    angle_noise: float = 0.0,
    samples: int = 2000,
    settle: int = 400,
) -> tuple[np.ndarray, float]:
    """Slip-estimate errors at a steady cruise ``speed`` (slip 0.2 m/s, traction), quantised by the
    encoder model."""
    r1, r2 = bench.tire_radius, bench.roller_radius
    roller_speed, tire_speed = speed / r2, (speed + 0.2) / r1
    encoder = EncoderModel(n, angle_noise)
    tire = make_velocity_estimator("kalman", n, T, bandwidth=150.0)
    roller = make_velocity_estimator("kalman", n, T, bandwidth=150.0)
    t = np.arange(samples) * T
    tire_angles = rng.uniform(0, 2 * np.pi) + tire_speed * t
    roller_angles = rng.uniform(0, 2 * np.pi) + roller_speed * t
    if angle_noise:
        tire_counts = [encoder.count(a, rng) for a in tire_angles]
        roller_counts = [encoder.count(a, rng) for a in roller_angles]
    else:  # EncoderModel.count without noise, vectorised
        tire_counts = (np.floor(tire_angles * n / (2 * np.pi)).astype(np.int64) % 2**32).tolist()
        roller_counts = (
            np.floor(roller_angles * n / (2 * np.pi)).astype(np.int64) % 2**32
        ).tolist()
    tire.reset(tire_counts[0], tire_speed)
    roller.reset(roller_counts[0], roller_speed)
    true_slip = r2 * roller_speed - r1 * tire_speed
    errors = [
        r2 * roller.update(roller_counts[k]) - r1 * tire.update(tire_counts[k]) - true_slip
        for k in range(1, samples)
    ]
    predicted = slip_noise(
        bench, tire, roller, tire_angle_noise=angle_noise, roller_angle_noise=angle_noise
    ).slip_noise
    return np.asarray(errors[settle:]), predicted


def test_slip_noise_around_eight_metres_per_second_matches_a_quantised_simulation(bench) -> None:
    """The computed σ_s (the documented slip resolution) against the encoders' real quantisation.

    The white-noise model holds on average over speeds: from 7.5 to 8.5 m/s
    the roller's count per sample sweeps a whole count, so the quantisation
    error's fraction is spread evenly.  At one steady speed the RMS differs
    (docs/hardware_protocol.md §7): checked here to lie within the documented
    0.5×–2.6× band.
    """
    rng = np.random.default_rng(6)
    mean_squares, predicted = [], 0.0
    for speed in np.linspace(7.5, 8.5, 21):
        errors, predicted = _steady_slip_errors(bench, float(speed), 4096, rng)
        mean_squares.append(float(np.mean(errors**2)))
    rms = np.sqrt(np.array(mean_squares))
    assert np.sqrt(np.mean(mean_squares)) == pytest.approx(predicted, rel=0.10)
    assert 0.5 * predicted < rms.min() and rms.max() < 2.6 * predicted


def test_encoder_noise_of_a_third_of_a_count_makes_the_prediction_hold_at_every_speed(
    bench,
) -> None:
    # 8.3 m/s: the roller advances by almost exactly 15 counts per sample, the worst case without
    # dither.
    rng = np.random.default_rng(7)
    errors, predicted = _steady_slip_errors(bench, 8.3, 4096, rng)
    assert np.sqrt(np.mean(errors**2)) > 2.0 * predicted
    count = 2 * np.pi / 4096
    errors, predicted = _steady_slip_errors(bench, 8.3, 4096, rng, angle_noise=0.35 * count)
    assert np.sqrt(np.mean(errors**2)) == pytest.approx(predicted, rel=0.10)


def _document_table() -> list[list[str]]:
    text = DOC.read_text(encoding="utf-8")
    block = text.split("<!-- slip-resolution-table")[1].split("<!-- end slip-resolution-table -->")[
        0
    ]
    rows = [
        line for line in block.splitlines() if line.startswith("| ") and re.match(r"\| \d", line)
    ]
    return [[cell.strip() for cell in row.strip("|").split("|")] for row in rows]


def test_the_documented_slip_resolution_table_is_what_the_code_computes(bench) -> None:
    rows = _document_table()
    assert [int(r[0]) for r in rows] == [1024, 4096, 16384, 65536]
    for cells in rows:
        n = int(cells[0])
        assert float(cells[1]) == pytest.approx(
            single_period_slip_quantum(bench, n, n, T), abs=5e-5
        )
        for column, bandwidth in ((2, 50.0), (3, 150.0), (4, 300.0)):
            estimator = make_velocity_estimator("kalman", n, T, bandwidth=bandwidth)
            expected = slip_noise(bench, estimator, estimator).slip_noise * 1e3
            assert float(cells[column]) == pytest.approx(expected, abs=5e-3), (n, bandwidth)
        difference = make_velocity_estimator("difference", n, T, window=8)
        assert float(cells[5]) == pytest.approx(
            slip_noise(bench, difference, difference).slip_noise * 1e3, abs=5e-3
        )
        default = make_velocity_estimator("kalman", n, T, bandwidth=150.0)
        assert float(cells[6]) == pytest.approx(
            slip_noise(bench, default, default).slip_ratio_noise * 100, abs=5e-4
        )


def test_quantisation_noise_is_one_count_over_root_twelve() -> None:
    assert quantisation_angle_noise(4096) == pytest.approx(2 * math.pi / 4096 / math.sqrt(12))
    assert quantisation_angle_noise(4096, 1e-3) == pytest.approx(
        math.hypot(2 * math.pi / 4096 / math.sqrt(12), 1e-3)
    )


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: make_velocity_estimator("median", 4096, T), "not one of"),
        (
            lambda: KalmanTrackingEstimator(4096, T, bandwidth=5000.0),
            r"bandwidth must be in \(0, 2000\]",
        ),
        (lambda: FiniteDifferenceEstimator(4096, T, window=0), "window must be an integer"),
        (lambda: KalmanTrackingEstimator(0, T), "counts_per_revolution"),
        (lambda: KalmanTrackingEstimator(4096, 0.0), "period must be"),
    ],
)
def test_bad_estimator_settings_are_refused_with_the_allowed_range(call, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()
