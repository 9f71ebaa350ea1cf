"""The degree-7 smoothstep used to blend ramp corners (docs/model.md §4).

S(u) = 35u⁴ − 84u⁵ + 70u⁶ − 20u⁷ on u ∈ [0, 1], 0 below, 1 above.  Its first
three derivatives vanish at both ends, so a quantity blended with it is C³
wherever the blend starts or stops.  A corner blends the *acceleration* with
S, so the speed is the second antiderivative of S and is C⁴.

Also provided: the first antiderivative P(u) = ∫₀ᵘ S, which the corner blend
integrates once more into the speed (∫₀¹ S = ½ by the symmetry
S(u) + S(1 − u) = 1, which is why the blended ramp rejoins the sharp one).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def _unit_interval(u: ArrayLike) -> FloatArray:
    clipped: FloatArray = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)  # numpy: untyped
    return clipped


def smoothstep7(u: ArrayLike) -> FloatArray:
    """S(u), clamped to 0 for u ≤ 0 and 1 for u ≥ 1."""
    x = _unit_interval(u)
    return x**4 * (35.0 + x * (-84.0 + x * (70.0 - 20.0 * x)))


def smoothstep7_derivative(u: ArrayLike, order: int) -> FloatArray:
    """dⁿS/duⁿ for n = 1, 2, 3 (zero outside [0, 1], continuous at both ends).

    S'   = 140 u³ (1 − u)³
    S''  = 420 u² (1 − u)² (1 − 2u)
    S''' = 840 u (1 − u) (5u² − 5u + 1)
    """
    x = _unit_interval(u)
    w = x * (1.0 - x)
    if order == 1:
        return 140.0 * w**3
    if order == 2:
        return 420.0 * w**2 * (1.0 - 2.0 * x)
    if order == 3:
        return 840.0 * w * (5.0 * x * x - 5.0 * x + 1.0)
    raise ValueError(f"smoothstep7_derivative: order must be 1, 2 or 3, got {order!r}")


def smoothstep7_integral(u: ArrayLike) -> FloatArray:
    """P(u) = ∫₀ᵘ S(ξ) dξ = 7u⁵ − 14u⁶ + 10u⁷ − 2.5u⁸ for u ∈ [0, 1].

    Continued as 0 for u ≤ 0 and as u − ½ for u ≥ 1 (S = 1 there), so P is
    the antiderivative of the clamped S on the whole line.
    """
    raw = np.asarray(u, dtype=float)
    x = _unit_interval(raw)
    inside = x**5 * (7.0 + x * (-14.0 + x * (10.0 - 2.5 * x)))
    return np.where(raw >= 1.0, raw - 0.5, inside)
