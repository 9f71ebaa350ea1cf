"""The slip reference: root of μ̂_ss(s, ω2) = μ_d on the stable branch (docs/model.md §4).

(4.18) **[fix]**: s_d is the root of the implicit equation
μ̂_ss(s_d, ω2d) = μ_d, taken on the stable branch, i.e. between s = 0 and the
peak of |μ̂_ss| in the direction sgn(μ_d) (the friction model's
:meth:`~tirebench_model.friction.base.FrictionModel.peak`: its first local
maximum, searched to the locked wheel in braking and to |λ| = λ_max in
traction).  On that branch μ̂_ss is monotonic in s, so the root is unique and
bracketed by [0, s_peak]; it is found with Chandrupatla's bracketing method
(:func:`scipy.optimize.elementwise.find_root`, the vectorised sibling of
brentq), elementwise so that one sample and an array of samples give the
same numbers.

The far end of the bracket comes from a :class:`FrictionPeakTable`
(exact peaks on a speed grid, linear in between).  The bracket is accepted
only if the map there is beyond the demand — then the map rises from 0 up to
the peak and, if the interpolated end overshoots it slightly, falls only to
a value still beyond μ_d, so the bracket holds exactly one root, the one on
the stable branch.  Otherwise the exact peak decides: a root below it, or
the demand is out of reach.

A map that is discontinuous at s = 0 (the thesis's lumped LuGre model:
μ_ss(0±) = ±μ_s) has no branch rising from zero: every |μ_d| < μ_s gives
s_d = 0 and the inversion is degenerate.  That is detected by probing the map
at s = ±ε.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import elementwise

from tirebench_model.friction.base import FrictionModel

from .friction_peaks import FrictionPeakTable, PeakCache

__all__ = ["JUMP_PROBE_SLIP", "JUMP_THRESHOLD", "PeakCache", "SlipInversion", "invert_steady_map"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Slip [m/s] at which a map continuous at s = 0 is still ≈ 0 (slopes of the
#: shipped maps are < 10³ s/m at v ≥ v_min) but a jump shows at full height.
JUMP_PROBE_SLIP = 1e-9
#: |μ_ss(±ε)| above this is a jump at s = 0 (a continuous map gives < 1e-6).
JUMP_THRESHOLD = 1e-3


@dataclass(frozen=True)
class SlipInversion:
    """Result of inverting the map at each sample.

    Attributes:
        slip_velocity: s_d [m/s]; NaN where the demand is out of reach or the
            map is degenerate.
        peak_slip_velocity: slip of the peak in the direction of μ_d [m/s]
            (interpolated between exact grid peaks, exact where the bracket
            needed it).
        peak_friction: μ̂_ss at that peak (signed) [-].
        peak_is_local_maximum: False where the peak is the search bound.
        reachable: a root exists on the stable branch and the map is not
            degenerate there.
        degenerate: the map jumps at s = 0 at this speed.
        jump_height: |μ̂_ss(sgn(μ_d)·ε)| (≈ μ_s where degenerate, ≈ 0 otherwise).
    """

    slip_velocity: FloatArray
    peak_slip_velocity: FloatArray
    peak_friction: FloatArray
    peak_is_local_maximum: BoolArray
    reachable: BoolArray
    degenerate: BoolArray
    jump_height: FloatArray


#: Chandrupatla to full double precision: the implicit-function derivatives
#: and the round trip through the plant compare s_d at the 1e-12 level (absolute and relative
#: slip tolerance; the residual tolerances are 0). Passed to find_root as a literal so that it
#: takes scipy's tolerance TypedDict.
ROOT_XATOL = 1e-15
ROOT_XRTOL = 4 * float(np.finfo(float).eps)


def invert_steady_map(
    friction_map: FrictionModel,
    roller_speed: ArrayLike,
    friction_demand: ArrayLike,
    peaks: FrictionPeakTable | PeakCache | None = None,
) -> SlipInversion:
    """s_d with μ̂_ss(s_d, ω2) = μ_d on the stable branch, elementwise (1-D).

    Args:
        friction_map: the controller's friction model μ̂ (its steady map).
        roller_speed: ω2d [rad/s], > 0.
        friction_demand: μ_d [-].
        peaks: where peaks come from: a :class:`FrictionPeakTable` over the
            maneuver's speeds, or a :class:`PeakCache` of exact peaks (a new
            cache when None).
    """
    if peaks is None:
        peaks = PeakCache(friction_map)
    omega2, mu_d = np.broadcast_arrays(
        np.atleast_1d(np.asarray(roller_speed, dtype=float)),
        np.atleast_1d(np.asarray(friction_demand, dtype=float)),
    )
    omega2, mu_d = omega2.ravel(), mu_d.ravel()
    # μ_d = 0 has its root at s = 0 in either direction; braking is looked up
    # only to have a finite peak in the report.
    direction = np.where(mu_d < 0.0, -1, 1)
    peak = peaks.lookup(omega2, direction)
    peak_slip = peak.slip_velocity.copy()
    peak_mu = peak.friction_coefficient.copy()
    peak_local = peak.is_local_maximum.copy()

    jump = np.abs(
        np.asarray(friction_map.steady_map(direction * JUMP_PROBE_SLIP, omega2), dtype=float)
    )
    degenerate = jump > JUMP_THRESHOLD
    demand = np.abs(mu_d)
    at_bracket_end = direction * np.asarray(friction_map.steady_map(peak_slip, omega2), dtype=float)
    bracketed = at_bracket_end >= demand
    for k in np.flatnonzero(~bracketed & ~degenerate):
        exact = peaks.exact(float(omega2[k]), int(direction[k]))
        peak_slip[k], peak_mu[k], peak_local[k] = (
            exact.slip_velocity,
            exact.friction_coefficient,
            exact.is_local_maximum,
        )
        at_bracket_end[k] = direction[k] * exact.friction_coefficient
        bracketed[k] = at_bracket_end[k] >= demand[k]
    reachable = bracketed & ~degenerate

    slip = np.full(omega2.shape, np.nan)
    slip[reachable & (mu_d == 0.0)] = 0.0
    at_end = reachable & (at_bracket_end == demand) & (mu_d != 0.0)
    slip[at_end] = peak_slip[at_end]
    solve = reachable & (mu_d != 0.0) & ~at_end
    if np.any(solve):
        w, target, end = omega2[solve], mu_d[solve], peak_slip[solve]

        def residual(s: FloatArray, omega: FloatArray, wanted: FloatArray) -> FloatArray:
            return np.asarray(friction_map.steady_map(s, omega), dtype=float) - wanted

        result = elementwise.find_root(
            residual,
            (np.minimum(0.0, end), np.maximum(0.0, end)),
            args=(w, target),
            tolerances={"xatol": ROOT_XATOL, "xrtol": ROOT_XRTOL, "fatol": 0.0, "frtol": 0.0},
        )
        if not np.all(result.success):
            bad = int(np.flatnonzero(~result.success)[0])
            raise RuntimeError(
                f"slip inversion did not converge at ω2 = {w[bad]:.6g} rad/s, μ_d = "
                f"{target[bad]:.6g} "
                f"(bracket [0, {end[bad]:.6g}] m/s, status {result.status[bad]})"
            )
        slip[solve] = result.x
    return SlipInversion(slip, peak_slip, peak_mu, peak_local, reachable, degenerate, jump)
