"""The statistics the fits report, against closed forms and simulated noise of known structure."""

from __future__ import annotations

import numpy as np
import pytest

from tirebench_identification.least_squares import fit_least_squares, integrated_autocorrelation
from tirebench_identification.residual_diagnostics import diagnose, runs_test


def test_covariance_of_a_linear_fit_is_the_textbook_one():
    rng = np.random.default_rng(11)
    x = np.linspace(-1.0, 2.0, 400)
    y = 0.3 + 1.7 * x + rng.normal(0.0, 0.05, x.size)
    design = np.column_stack([np.ones_like(x), x])
    result = fit_least_squares(
        lambda p: design @ p - y, np.zeros(2), np.full(2, -10.0), np.full(2, 10.0)
    )
    expected_x, *_ = np.linalg.lstsq(design, y, rcond=None)
    residual = design @ expected_x - y
    s2 = residual @ residual / (x.size - 2)
    np.testing.assert_allclose(result.x, expected_x, rtol=1e-7)
    # White residuals: τ ≈ 1, so the covariance is s²(XᵀX)⁻¹ within τ's sampling noise.
    assert result.autocorrelation_time < 1.3
    np.testing.assert_allclose(
        result.covariance / result.autocorrelation_time,
        s2 * np.linalg.inv(design.T @ design),
        rtol=1e-6,
    )


def test_autocorrelation_time_of_an_ar1_sequence():
    rng = np.random.default_rng(3)
    phi, n = 0.8, 200_000
    noise = rng.normal(size=n)
    x = np.empty(n)
    x[0] = noise[0]
    for k in range(1, n):
        x[k] = phi * x[k - 1] + noise[k]
    assert integrated_autocorrelation(x, max_lag=200) == pytest.approx(
        (1 + phi) / (1 - phi), rel=0.1
    )


def test_runs_test_accepts_noise_and_rejects_stretches():
    rng = np.random.default_rng(5)
    assert runs_test([rng.normal(size=500)])[2] > 1e-3
    assert runs_test([np.sin(np.linspace(0.0, 6.0 * np.pi, 500))])[2] < 1e-10


def test_diagnostics_tell_noise_from_a_missed_trend():
    rng = np.random.default_rng(8)
    lam = np.linspace(-0.1, 0.05, 600)
    noise = rng.normal(0.0, 0.01, lam.size)
    assert not diagnose([noise[:300], noise[300:]], [lam[:300], lam[300:]]).structured
    trend = noise + 0.02 * np.cos(40.0 * lam)
    report = diagnose([trend[:300], trend[300:]], [lam[:300], lam[300:]])
    # The trend also lengthens the residuals' autocorrelation time, which widens the bins' errors: p
    # is still tiny.
    assert report.structured and report.binned.p_value < 1e-5 and "STRUCTURED" in report.describe()
