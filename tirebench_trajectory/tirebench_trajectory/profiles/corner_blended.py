"""Piecewise-linear profiles with smoothstep-blended corners (docs/model.md §4).

The sharp profile is the polyline through knots (t_k, x_k), held constant
before the first knot and after the last.  At every knot the slope jumps by
Δa_k; the blended profile replaces that jump in the *derivative* by the
degree-7 smoothstep over a window of width w (the blend time, 0.2 s by
default) centred on the knot:

    ẋ(t) = a_0 + Σ_k Δa_k · S((t − t_k)/w + ½)
    x(t) = x_0 + Σ_k Δa_k · w · H((t − t_k)/w),
    H(y) = 0 (y ≤ −½),  P(y + ½) (|y| < ½),  y (y ≥ ½),

with S the smoothstep and P = ∫S (see :mod:`tirebench_trajectory.smoothstep`).
Because ∫₀¹ S = ½, H(y) = y past the window: outside the blends x equals the
sharp polyline exactly, as §4 requires.  ẋ is C³ (S has three vanishing
derivatives at both ends), so x is C⁴.

This one class gives the speed ramps (one segment), and for slip-commanded
maneuvers both slow sweeps (long segments) and smoothed steps (segments as
short as the blend time).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq

from ..smoothstep import smoothstep7, smoothstep7_derivative, smoothstep7_integral
from .base import ProfileDerivatives, SmoothProfile, as_time_array

#: docs/model.md §4: the acceleration blends over 0.2 s centred on each corner.
DEFAULT_BLEND_TIME = 0.2


class CornerBlendedProfile(SmoothProfile):
    """Polyline through (knot_times, knot_values) with blended corners.

    Args:
        knot_times: strictly increasing times of the corners [s]; consecutive
            knots at least ``blend_time`` apart so that blends never overlap.
        knot_values: profile value at each knot (same length, ≥ 2 knots).
        blend_time: width w of each corner blend [s], > 0.
        label: what :meth:`describe` says (default: the knots).
    """

    kind = "polyline"

    def __init__(
        self,
        knot_times: Sequence[float],
        knot_values: Sequence[float],
        blend_time: float = DEFAULT_BLEND_TIME,
        label: str | None = None,
    ) -> None:
        times = np.asarray(knot_times, dtype=float)
        values = np.asarray(knot_values, dtype=float)
        if times.ndim != 1 or values.ndim != 1 or times.size != values.size:
            raise ValueError(
                "corner-blended profile: knot_times and knot_values must be 1-D lists of "
                f"equal length, got {times.shape} and {values.shape}"
            )
        if times.size < 2:
            raise ValueError(f"corner-blended profile: needs at least 2 knots, got {times.size}")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values))):
            raise ValueError("corner-blended profile: knot times and values must be finite")
        if not (math.isfinite(blend_time) and blend_time > 0.0):
            raise ValueError(
                f"corner-blended profile: blend_time must be > 0 s, got {blend_time!r}"
            )
        spacing = np.diff(times)
        # Relative slack: knots written as 1.0 and 1.2 are 0.19999999999999996 apart.
        too_close = np.flatnonzero(spacing < blend_time * (1.0 - 1e-9))
        if too_close.size:
            k = int(too_close[0])
            raise ValueError(
                f"corner-blended profile: knots {k} (t = {times[k]:g} s) and {k + 1} "
                f"(t = {times[k + 1]:g} s) are {spacing[k]:g} s apart; they must be at least "
                f"the blend time {blend_time:g} s apart (times strictly increasing) so that "
                "corner blends do not overlap"
            )
        self.knot_times = times
        self.knot_values = values
        self.blend_time = float(blend_time)
        self.label = label
        slopes = np.concatenate(([0.0], np.diff(values) / spacing, [0.0]))
        #: Δa_k, the slope change at each knot.
        self.slope_changes = np.diff(slopes)

    def evaluate(self, time: ArrayLike) -> ProfileDerivatives:
        t = as_time_array(time)
        w = self.blend_time
        # (…, K): one column per corner.
        y = (t[..., np.newaxis] - self.knot_times) / w
        u = y + 0.5
        da = self.slope_changes
        value = self.knot_values[0] + w * np.sum(da * smoothstep7_integral(u), axis=-1)
        first = np.sum(da * smoothstep7(u), axis=-1)
        second = np.sum(da * smoothstep7_derivative(u, 1), axis=-1) / w
        third = np.sum(da * smoothstep7_derivative(u, 2), axis=-1) / (w * w)
        return ProfileDerivatives(value, first, second, third)

    def value_range(self) -> tuple[float, float]:
        """(min, max) of the blended profile over all times.

        Outside the windows the profile is linear, so its extremes there are
        at window ends.  Inside a window ẋ = a⁻ + Δa·S(u) moves monotonically
        from the slope before the knot, a⁻, to the slope after it; the profile
        has an interior extremum only where those slopes have opposite signs,
        at S(u*) = −a⁻/Δa, which is solved for (S is invertible on [0, 1]).
        """
        w = self.blend_time
        slopes_before = np.concatenate(
            ([0.0], np.diff(self.knot_values) / np.diff(self.knot_times))
        )
        probes = [self.knot_times - 0.5 * w, self.knot_times + 0.5 * w]
        for knot_time, before, change in zip(
            self.knot_times, slopes_before, self.slope_changes, strict=True
        ):
            after = before + change
            if before * after < 0.0:
                target = -before / change
                u_star = brentq(lambda u: float(smoothstep7(u)) - target, 0.0, 1.0, xtol=1e-15)  # noqa: B023 (called in this iteration)
                probes.append(np.array([knot_time + (u_star - 0.5) * w]))
        values = self.evaluate(np.concatenate(probes)).value
        return float(values.min()), float(values.max())

    def describe(self) -> str:
        if self.label:
            return self.label
        knots = ", ".join(
            f"({t:g} s, {x:g})" for t, x in zip(self.knot_times, self.knot_values, strict=True)
        )
        return f"polyline through {knots}, corners blended over {self.blend_time:g} s"


def ramp_profile(
    start_value: float,
    end_value: float,
    rate: float,
    start_time: float,
    blend_time: float = DEFAULT_BLEND_TIME,
) -> CornerBlendedProfile:
    """A ramp from ``start_value`` to ``end_value`` at a constant ``rate``.

    Held at ``start_value`` before ``start_time`` [s], then changes at
    ``rate`` [unit/s] (signed: it must carry the sign of end − start) until it
    reaches ``end_value``, then held.  docs/model.md §4: e.g. the 4 → 8 m/s ramp at
    1 m/s² from t = 1 s, or the braking ramp 8 → 4 m/s at −1 m/s².
    """
    for label, value in (
        ("start", start_value),
        ("end", end_value),
        ("rate", rate),
        ("start_time", start_time),
    ):
        if not math.isfinite(value):
            raise ValueError(f"ramp profile: {label} must be finite, got {value!r}")
    change = end_value - start_value
    if change == 0.0:
        raise ValueError(
            f"ramp profile: start and end are both {start_value:g}; use a constant profile"
        )
    if rate == 0.0 or math.copysign(1.0, rate) != math.copysign(1.0, change):
        raise ValueError(
            f"ramp profile: rate {rate:g}/s must be non-zero and have the sign of "
            f"end − start = {change:g} (ramp {start_value:g} → {end_value:g})"
        )
    duration = change / rate
    label = (
        f"ramp {start_value:g} → {end_value:g} at {rate:g}/s from t = {start_time:g} s, "
        f"corners blended over {blend_time:g} s"
    )
    return CornerBlendedProfile(
        [start_time, start_time + duration], [start_value, end_value], blend_time, label
    )
