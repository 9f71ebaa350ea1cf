"""The degree-7 smoothstep against its defining properties (docs/model.md §4)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from tirebench_trajectory.smoothstep import (
    smoothstep7,
    smoothstep7_derivative,
    smoothstep7_integral,
)

INTERIOR = np.linspace(0.01, 0.99, 99)
H = 1e-5


def central_difference(function, u: np.ndarray) -> np.ndarray:
    return (function(u + H) - function(u - H)) / (2.0 * H)


def test_end_values_and_symmetry() -> None:
    assert smoothstep7(0.0) == 0.0 and smoothstep7(1.0) == 1.0
    assert smoothstep7(-3.0) == 0.0 and smoothstep7(4.0) == 1.0
    # S(u) + S(1 − u) = 1 is what makes the blended ramp rejoin the sharp one.
    np.testing.assert_allclose(smoothstep7(INTERIOR) + smoothstep7(1.0 - INTERIOR), 1.0, atol=1e-14)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_derivatives_match_finite_differences(order: int) -> None:
    lower = smoothstep7 if order == 1 else (lambda u: smoothstep7_derivative(u, order - 1))
    np.testing.assert_allclose(
        smoothstep7_derivative(INTERIOR, order),
        central_difference(lower, INTERIOR),
        rtol=0,
        atol=1e-6 * 10**order,
    )


@pytest.mark.parametrize("order", [1, 2, 3])
def test_first_three_derivatives_vanish_at_both_ends(order: int) -> None:
    # C³ joins: the blended acceleration meets the constant ones smoothly.
    assert smoothstep7_derivative(np.array([0.0, 1.0]), order) == pytest.approx([0.0, 0.0], abs=0)
    # ... and outside the interval.
    assert np.all(smoothstep7_derivative(np.array([-1.0, 2.0]), order) == 0.0)


def test_integral_is_the_antiderivative_on_the_whole_line() -> None:
    u = np.linspace(-0.5, 1.5, 41)
    expected = np.array([quad(smoothstep7, -1.0, x, points=[0.0, 1.0])[0] for x in u])
    np.testing.assert_allclose(smoothstep7_integral(u), expected, atol=1e-12)
    assert smoothstep7_integral(1.0) == pytest.approx(0.5, abs=1e-15)


def test_bad_order_is_refused() -> None:
    with pytest.raises(ValueError, match="order must be 1, 2 or 3"):
        smoothstep7_derivative(0.5, 4)
