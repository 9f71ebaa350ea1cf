"""Slip on the stable branch of a steady-state map: μ_ss(s, ω2) = μ, docs/model.md §4 (4.18) [fix].

The stable branch runs from s = 0 to the peak of |μ_ss| in the direction of
sgn(μ) (:mod:`.peak`); on it the map is monotone, so the root is unique.  A
map that jumps at s = 0 (``lugre_lumped``: the peak is at s = 0⁺) has a
stable branch of zero length: every |μ| below the jump gives s = 0, and the
inversion is *degenerate* — reported as such, never silently used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scipy.optimize import brentq

from .base import FrictionModel, FrictionPeak


@dataclass(frozen=True)
class SlipInversion:
    """Result of inverting μ_ss at one roller speed.

    Attributes:
        slip_velocity: s [m/s] on the stable branch (NaN when infeasible).
        peak: the peak of the map in the direction of sgn(μ).
        feasible: |μ| ≤ |μ_peak|.
        degenerate: the stable branch has zero length (map jumps at s = 0).
    """

    slip_velocity: float
    peak: FrictionPeak
    feasible: bool
    degenerate: bool


def stable_branch_slip(
    model: FrictionModel, friction_coefficient: float, roller_speed: float
) -> SlipInversion:
    """The s with μ_ss(s, ω2) = μ between s = 0 and the peak in the direction of sgn(μ)."""
    if not math.isfinite(friction_coefficient):
        raise ValueError(f"friction coefficient must be finite, got {friction_coefficient!r}")
    direction = 1 if friction_coefficient >= 0.0 else -1
    peak = model.peak(roller_speed, direction)
    target = abs(friction_coefficient)
    reach = abs(peak.friction_coefficient)
    degenerate = peak.slip_velocity == 0.0
    if target > reach:
        return SlipInversion(math.nan, peak, False, degenerate)
    if target == 0.0 or degenerate:
        return SlipInversion(0.0, peak, True, degenerate)
    bound = abs(peak.slip_velocity)

    def excess(distance: float) -> float:
        return direction * float(model.steady_map(direction * distance, roller_speed)) - target

    if excess(bound) <= 0.0:
        return SlipInversion(direction * bound, peak, True, False)
    root = brentq(excess, 0.0, bound, xtol=1e-13, rtol=1e-13)
    return SlipInversion(direction * root, peak, True, False)
