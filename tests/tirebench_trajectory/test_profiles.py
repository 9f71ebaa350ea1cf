"""Speed/slip profiles: analytic derivatives, C³ corners, shapes (docs/model.md §4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tirebench_trajectory.profiles import (
    ConstantProfile,
    CornerBlendedProfile,
    SinusoidProfile,
    SmoothingSplineProfile,
    SmoothProfile,
    ramp_profile,
)

H = 1e-5


def derivative_stack(profile: SmoothProfile, t: np.ndarray) -> np.ndarray:
    d = profile.evaluate(t)
    return np.stack([d.value, d.first, d.second, d.third])


def assert_derivatives_match_finite_differences(profile: SmoothProfile, t: np.ndarray) -> None:
    """Each analytic derivative against the central difference of the one below."""
    exact = derivative_stack(profile, t)
    ahead = derivative_stack(profile, t + H)
    behind = derivative_stack(profile, t - H)
    numeric = (ahead - behind) / (2.0 * H)
    for order in (1, 2, 3):
        scale = max(1.0, float(np.max(np.abs(exact[order]))))
        np.testing.assert_allclose(
            exact[order],
            numeric[order - 1],
            rtol=0,
            atol=2e-6 * scale,
            err_msg=f"derivative of order {order}",
        )


PROFILES = {
    "constant": ConstantProfile(8.0),
    "ramp": ramp_profile(4.0, 8.0, 1.0, 1.0),
    "braking_ramp": ramp_profile(8.0, 4.0, -1.0, 1.0),
    "steps": CornerBlendedProfile([1.0, 1.2, 3.0, 3.3, 5.0], [0.0, -0.1, -0.1, 0.05, 0.05], 0.2),
    "sinusoid": SinusoidProfile(6.0, 2.0, 0.2),
    "sinusoid_phase": SinusoidProfile(3.0, 1.0, 0.7, phase=0.4),
}


@pytest.mark.parametrize("name", sorted(PROFILES))
def test_derivatives_match_finite_differences(name: str) -> None:
    # Dense enough to land inside every 0.2 s corner blend many times.
    t = np.linspace(0.0, 10.0, 4001)
    assert_derivatives_match_finite_differences(PROFILES[name], t)


def test_ramp_equals_sharp_ramp_outside_the_blends() -> None:
    ramp = ramp_profile(4.0, 8.0, 1.0, 1.0, blend_time=0.2)
    t = np.linspace(0.0, 10.0, 10001)
    outside = (np.abs(t - 1.0) >= 0.1) & (np.abs(t - 5.0) >= 0.1)
    sharp = np.clip(4.0 + (t - 1.0), 4.0, 8.0)
    d = ramp.evaluate(t[outside])
    np.testing.assert_allclose(d.value, sharp[outside], rtol=0, atol=1e-12)
    sharp_slope = np.where((t[outside] > 1.0) & (t[outside] < 5.0), 1.0, 0.0)
    np.testing.assert_allclose(d.first, sharp_slope, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d.second, 0.0, atol=1e-12)
    np.testing.assert_allclose(d.third, 0.0, atol=1e-12)


def test_ramp_corner_is_centred_with_half_the_slope() -> None:
    ramp = ramp_profile(4.0, 8.0, 1.0, 1.0, blend_time=0.2)
    d = ramp.evaluate(np.array([1.0, 5.0]))
    # At the corner the acceleration is the mean of the two slopes, and the
    # speed sits above the sharp corner by w·Δa·P(½) = 0.2·(7/32 − 14/64 + 10/128 − 2.5/256).
    lift = 0.2 * (7 / 2**5 - 14 / 2**6 + 10 / 2**7 - 2.5 / 2**8)
    np.testing.assert_allclose(d.first, [0.5, 0.5], atol=1e-15)
    np.testing.assert_allclose(d.value, [4.0 + lift, 8.0 - lift], atol=1e-14)


@pytest.mark.parametrize("edge", [0.9, 1.1, 4.9, 5.1])
def test_ramp_corners_are_c3(edge: float) -> None:
    """Value and derivatives up to the third are continuous at the blend edges.

    A jump in any of them would show as a difference that does not shrink
    with ε; a C³ function (here C⁴) differs by O(ε).
    """
    ramp = ramp_profile(4.0, 8.0, 1.0, 1.0, blend_time=0.2)
    for epsilon in (1e-4, 1e-6):
        left = derivative_stack(ramp, np.array([edge - epsilon]))[:, 0]
        right = derivative_stack(ramp, np.array([edge + epsilon]))[:, 0]
        # v⁗ = Δa·S'''(u)/w³ is at most ≈ 6.5e3 m/s⁵ and vanishes at the edges,
        # so a continuous v''' changes by far less than 2e3·ε across 2ε there.
        assert np.all(np.abs(right - left) <= 2e3 * epsilon), (edge, epsilon, right - left)


def test_ramp_reaches_its_end_value_at_the_right_time() -> None:
    braking = ramp_profile(8.0, 4.0, -1.0, 1.0)
    np.testing.assert_array_equal(braking.knot_times, [1.0, 5.0])
    assert braking.evaluate(np.array([5.2])).value[0] == pytest.approx(4.0, abs=1e-13)
    assert braking.value_range() == pytest.approx((4.0, 8.0), abs=1e-13)


@pytest.mark.parametrize(
    "times, values",
    [
        ([0.0, 1.0, 2.0], [0.0, 1.0, 0.0]),  # symmetric peak
        ([0.0, 1.0, 1.5], [0.0, 1.0, -2.0]),  # asymmetric peak: extremum off the knot
        ([0.0, 0.6, 3.0, 3.4], [1.0, -0.5, 0.3, 0.3]),
    ],  # valley, then a rise
)
def test_value_range_matches_a_dense_scan(times: list[float], values: list[float]) -> None:
    # At a peak corner the blend rounds the profile below the knot value.
    profile = CornerBlendedProfile(times, values, 0.4)
    low, high = profile.value_range()
    dense = profile.evaluate(np.linspace(-1.0, 5.0, 600001)).value
    assert low == pytest.approx(dense.min(), abs=1e-9)
    assert high == pytest.approx(dense.max(), abs=1e-9)
    assert high < max(values) or low > min(values)


def test_sinusoid_minimum() -> None:
    sine = SinusoidProfile(6.0, 2.0, 0.2)
    values = sine.evaluate(np.linspace(0.0, 5.0, 50001)).value
    assert values.min() == pytest.approx(sine.minimum(), abs=1e-9)
    assert sine.minimum() == 4.0


@pytest.mark.parametrize(
    "build, message",
    [
        (lambda: ramp_profile(4.0, 8.0, -1.0, 1.0), "sign of end − start"),
        (lambda: ramp_profile(4.0, 4.0, 1.0, 1.0), "use a constant profile"),
        (lambda: ramp_profile(4.0, 4.1, 1.0, 1.0, blend_time=0.2), "at least the blend time"),
        (lambda: CornerBlendedProfile([0.0], [1.0]), "at least 2 knots"),
        (lambda: CornerBlendedProfile([0.0, 1.0], [1.0, math.nan]), "finite"),
        (lambda: CornerBlendedProfile([1.0, 0.0], [1.0, 2.0]), "strictly increasing"),
        (
            lambda: CornerBlendedProfile([0.0, 1.0], [1.0, 2.0], blend_time=0.0),
            "blend_time must be > 0",
        ),
        (lambda: SinusoidProfile(6.0, -1.0, 0.2), "amplitude must be ≥ 0"),
        (lambda: SinusoidProfile(6.0, 1.0, 0.0), "frequency must be > 0"),
        (lambda: ConstantProfile(math.inf), "must be finite"),
    ],
)
def test_bad_profile_parameters_are_refused(build, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        build()


def test_non_finite_time_is_refused() -> None:
    with pytest.raises(ValueError, match="entry 1"):
        ConstantProfile(1.0).evaluate([0.0, math.nan])


class TestSmoothingSpline:
    times = np.linspace(0.0, 10.0, 201)
    omega = 2.0 * math.pi * 0.2

    def test_interpolating_spline_recovers_a_known_signal_and_its_derivatives(self) -> None:
        spline = SmoothingSplineProfile(
            self.times, 6.0 + 2.0 * np.sin(self.omega * self.times), 0.0
        )
        t = np.linspace(0.5, 9.5, 901)  # away from the ends, where not-a-knot is least accurate
        d = spline.evaluate(t)
        w = self.omega
        np.testing.assert_allclose(d.value, 6.0 + 2.0 * np.sin(w * t), atol=1e-9)
        np.testing.assert_allclose(d.first, 2.0 * w * np.cos(w * t), atol=1e-7)
        np.testing.assert_allclose(d.second, -2.0 * w**2 * np.sin(w * t), atol=1e-5)
        np.testing.assert_allclose(d.third, -2.0 * w**3 * np.cos(w * t), atol=1e-3)

    def test_smoothing_keeps_the_residual_within_its_bound(self) -> None:
        rng = np.random.default_rng(7)
        clean = 6.0 + 2.0 * np.sin(self.omega * self.times)
        noisy = clean + rng.normal(0.0, 0.02, self.times.size)
        spline = SmoothingSplineProfile(self.times, noisy, smoothing_rms=0.02)
        residual = spline.evaluate(self.times).value - noisy
        assert np.sqrt(np.mean(residual**2)) <= 0.02 * (1 + 1e-3)
        # The fit is closer to the clean signal than the noisy samples are.
        assert np.sqrt(np.mean((spline.evaluate(self.times).value - clean) ** 2)) < 0.02

    def test_derivatives_match_finite_differences_and_are_c3_at_knots(self) -> None:
        rng = np.random.default_rng(3)
        spline = SmoothingSplineProfile(
            self.times, 5.0 + rng.normal(0.0, 0.05, self.times.size), 0.05
        )
        assert_derivatives_match_finite_differences(spline, np.linspace(0.1, 9.9, 997))
        knots = spline._derivatives[0].t[6:-6]
        assert knots.size > 0
        left = derivative_stack(spline, knots - 1e-7)
        right = derivative_stack(spline, knots + 1e-7)
        scale = np.max(np.abs(derivative_stack(spline, self.times)), axis=1, keepdims=True)
        assert np.all(np.abs(right - left) <= 1e-4 * scale)

    def test_evaluation_outside_the_samples_is_refused(self) -> None:
        spline = SmoothingSplineProfile(self.times, np.full(self.times.size, 5.0), 0.0)
        with pytest.raises(ValueError, match=r"defined for t in \[0, 10\] s"):
            spline.evaluate([10.5])
        # Step-grid rounding at the end is absorbed.
        assert spline.evaluate([10.0 + 1e-12]).value[0] == pytest.approx(5.0)
