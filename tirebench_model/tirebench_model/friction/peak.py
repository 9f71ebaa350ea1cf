"""The peak of a steady-state friction map at one roller speed, docs/model.md §4.

"The peak" of μ_ss at a speed is its first local maximum of |μ_ss| going out
from s = 0 in one direction, searched up to the locked wheel (s = R2·ω2) in
braking and up to |λ| = λ_max in traction; where there is none, the value at
the search bound.  The stable branch of the map runs from s = 0 to it.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from .base import FrictionModel, FrictionPeak

# Geometric spacing resolves the steep rise at small slip, linear the rest.
_SEARCH_GRID = np.concatenate(
    (np.geomspace(1e-7, 1e-2, 48, endpoint=False), np.linspace(1e-2, 1.0, 208))
)
#: Distance from s = 0 at which a peak "at the origin" is evaluated (Coulomb-like maps).
_ORIGIN_OFFSET = 1e-12


def slip_search_bound(
    roller_surface_speed: float, direction: int, slip_ratio_limit: float
) -> float:
    """|s| at the end of the peak search for v = R2·ω2 > 0 [m/s].

    Braking (direction +1): the locked wheel, s = v.  Traction (−1): |λ| =
    |s|/(v + |s|) = λ_max, i.e. |s| = λ_max·v/(1 − λ_max).
    """
    if direction > 0:
        return roller_surface_speed
    return slip_ratio_limit * roller_surface_speed / (1.0 - slip_ratio_limit)


def find_peak(model: FrictionModel, roller_speed: float, direction: int) -> FrictionPeak:
    """First local maximum of |μ_ss(s, ω2)| from s = 0 in ``direction`` (±1).

    Uses the analytic ∂μ_ss/∂s (the outward slope of |μ_ss|) on a grid, then
    a root of it between the grid points that bracket its first sign change.
    A map whose slope is already negative just off s = 0 (the lumped LuGre
    model's Coulomb jump) peaks at s = 0⁺: slip 0, μ its one-sided limit.
    For ω2 < 0 the map's odd symmetry μ_ss(−s, −ω2) = −μ_ss(s, ω2) is used.
    """
    if direction not in (1, -1):
        raise ValueError(
            f"direction must be +1 (braking, s > 0) or -1 (traction, s < 0), got {direction!r}"
        )
    if not math.isfinite(roller_speed) or roller_speed == 0.0:
        raise ValueError(
            "roller speed must be finite and non-zero to bound the peak search, got "
            f"{roller_speed!r}"
        )
    if roller_speed < 0.0:
        mirrored = find_peak(model, -roller_speed, -direction)
        return FrictionPeak(
            -mirrored.slip_velocity, -mirrored.friction_coefficient, mirrored.is_local_maximum
        )

    bound = slip_search_bound(model.roller_radius * roller_speed, direction, model.slip_ratio_limit)
    # The map has a kink at the locked wheel (ω1 changes sign there); the slope
    # that matters is the one from inside the search range.
    distance = bound * _SEARCH_GRID
    distance[-1] = bound * (1.0 - 1e-12)
    slope = model.steady_map_partials(direction * distance, roller_speed).d_slip

    def outward_slope(t: float) -> float:
        return float(model.steady_map_partials(direction * t, roller_speed).d_slip)

    falling = np.flatnonzero(~(slope > 0.0))
    if falling.size == 0:
        mu = float(model.steady_map(direction * bound, roller_speed))
        return FrictionPeak(direction * bound, mu, False)
    first = int(falling[0])
    if first == 0:
        mu = float(model.steady_map(direction * _ORIGIN_OFFSET, roller_speed))
        return FrictionPeak(0.0, mu, True)
    t_peak = brentq(
        outward_slope, distance[first - 1], distance[first], xtol=1e-12 * bound, rtol=1e-12
    )
    return FrictionPeak(
        direction * t_peak, float(model.steady_map(direction * t_peak, roller_speed)), True
    )
