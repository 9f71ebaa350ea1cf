"""What every LuGre model shares: the Stribeck curve, the steady-state map, the bristle state.

The steady-state map of each LuGre model of docs/model.md §3 has the form
μ_ss = sgn(s)·G(|s|, r) + σ2·s, where r = R1|ω1| is the tire surface speed
[m/s] and G is the model's "patch function".  It is written in (s, ω2) with
ω1 = (R2ω2 − s)/R1 substituted (so r = |R2ω2 − s|); the partials follow from
those of G by the chain rule in :func:`_map_from_patch`.  Every formula is
arranged so that nothing divides by a = |s| where the limit a → 0 is finite:
the Stribeck curve enters only through g, A = a·g'(a) and A2 = a²·g''(a),
all bounded at a = 0.

Each formula is written once for numpy arrays and for plain floats
(:mod:`..ops`): a single (s, ω2) — the controller's and the stateless plant's
case — is evaluated with the math module, an array with numpy.  At
standstill (s = 0 and ω1 = 0) the rolling and distributed maps are not
differentiable; their partials there are NaN.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ..base import (
    FloatArray,
    FrictionModel,
    FrictionPeak,
    FrictionState,
    MapPartials,
    StateStiffness,
)
from ..contact_patch import PatchCells
from ..ops import ARRAY, FLOAT, Ops, Value, scalar_pair
from ..peak import find_peak
from .parameters import LuGreParameters


class PatchPartials(NamedTuple):
    """G(a, r) and its partials in a = |s| [m/s] and r = R1|ω1| [m/s]."""

    value: Value
    a: Value
    r: Value
    aa: Value
    ar: Value
    rr: Value


def _map_from_patch(
    patch: PatchPartials,
    slip: Value,
    tire_direction: Value,
    roller_radius: float,
    viscous: float,
    ops: Ops,
) -> MapPartials:
    """μ_ss = σ·G(|s|, |R2ω2 − s|) + σ2·s and its partials in (s, ω2).

    σ = sgn(s), σ1 = sgn(ω1) = sgn(R2ω2 − s); ∂a/∂s = σ, ∂r/∂s = −σ1,
    ∂r/∂ω2 = R2·σ1, and σ² = σ1² = 1 where they multiply.  At the kinks
    s = 0 and ω1 = 0 (sgn = 0) the result is the mean of the one-sided values.
    """
    sign = ops.sign(slip)
    r2 = roller_radius
    return MapPartials(
        mu=sign * patch.value + viscous * slip,
        d_slip=patch.a - sign * tire_direction * patch.r + viscous,
        d_roller_speed=sign * tire_direction * r2 * patch.r,
        d_slip_slip=sign * patch.aa - 2.0 * tire_direction * patch.ar + sign * patch.rr,
        d_slip_roller_speed=r2 * (tire_direction * patch.ar - sign * patch.rr),
        d_roller_speed_roller_speed=sign * r2 * r2 * patch.rr,
    )


_NAN_PARTIALS = PatchPartials(*([math.nan] * 6))


class LuGreModel(FrictionModel):
    """A LuGre model of docs/model.md §3: a bristle state that relaxes linearly.

    Per bristle state z_j (one lumped, or the N cells of the patch):

        dz_j/dt = u_j − λ·z_j,   λ = σ0|s|/g(s) + κ·R1|ω1| + c,   u_j = s + c·z_{j−1}
        μ = σ0·Σ W_j z_j + σ1·Σ W_j dz_j/dt + σ2·s

    with κ the rolling term (:attr:`rolling_coefficient`, 0 without it) and
    c = R1|ω1|/Δζ the transport through the patch cells (:attr:`cells`, None
    for a lumped state: c = 0, one state of weight 1).  This is what the
    friction-state observer (docs/model.md §5.1) and identification's exact
    replay read of a model; they ask for it through the friction registry
    (:func:`..registry.capability`).  Subclasses give the patch function G of
    their steady-state map and their state equations.
    """

    #: κ in the relaxation rate [1/m]; 0 for the models without the rolling term.
    rolling_coefficient: float = 0.0
    #: Number of bristle states: 1 for a lumped model, N for the patch cells.
    cell_count: int = 1
    #: The patch cells the state is transported through; None for a lumped state.
    cells: PatchCells | None = None

    def __init__(
        self,
        lugre: LuGreParameters,
        tire_radius: float,
        roller_radius: float,
        slip_ratio_limit: float = 0.95,
    ) -> None:
        self.parameters = lugre
        self.tire_radius = float(tire_radius)
        self.roller_radius = float(roller_radius)
        self.slip_ratio_limit = float(slip_ratio_limit)
        self._sigma0 = lugre.bristle_stiffness
        self._sigma1 = lugre.bristle_damping
        self._sigma2 = lugre.viscous_friction
        self._mu_c = lugre.coulomb_friction
        self._delta = lugre.static_friction - lugre.coulomb_friction
        self._inv_vs = 1.0 / lugre.stribeck_velocity
        self._alpha = lugre.stribeck_exponent

    @property
    def state_size(self) -> int:
        """One bristle state per cell (:attr:`cell_count`)."""
        return self.cell_count

    def steady_state(self, slip_velocity: float, tire_speed: float) -> FloatArray:
        """The model's own steady state of its state equations."""
        raise NotImplementedError

    def stribeck(self, slip_velocity: float) -> float:
        """g(s) for one slip value (the plant's hot path uses math, not numpy)."""
        return self._mu_c + self._delta * math.exp(
            -((abs(slip_velocity) * self._inv_vs) ** self._alpha)
        )

    def state_stiffness(self, slip_velocity: float, tire_speed: float) -> StateStiffness:
        """σ1 + σ2, the bristle relaxation σ0|s|/g(s) and no transport (a lumped state)."""
        s = slip_velocity
        return StateStiffness(
            self._sigma1 + self._sigma2, self._sigma0 * abs(s) / self.stribeck(s), 0.0
        )

    def steady_map(self, slip_velocity: ArrayLike, roller_speed: ArrayLike) -> FrictionState:
        """μ_ss(s, ω2); a float for a single (s, ω2), an array otherwise."""
        pair = scalar_pair(slip_velocity, roller_speed)
        if pair is not None:
            s, w2 = pair
            r = abs(self.roller_radius * w2 - s)
            if s == 0.0:
                return 0.0
            return math.copysign(self._patch_value(abs(s), r, FLOAT), s) + self._sigma2 * s
        slips, w2s = np.broadcast_arrays(
            np.asarray(slip_velocity, dtype=float), np.asarray(roller_speed, dtype=float)
        )
        a, rs = np.abs(slips), np.abs(self.roller_radius * w2s - slips)
        with np.errstate(divide="ignore", invalid="ignore"):
            value = self._patch_value(a, rs, ARRAY)
        mu: FloatArray = np.where(a == 0.0, 0.0, np.sign(slips) * value) + self._sigma2 * slips
        return mu

    def steady_map_scalar(self, slip_velocity: float, roller_speed: float) -> float:
        """μ_ss for one (s, ω2) as a float (the stateless plant's hot path)."""
        return float(self.steady_map(float(slip_velocity), float(roller_speed)))

    def steady_map_partials(self, slip_velocity: ArrayLike, roller_speed: ArrayLike) -> MapPartials:
        """μ_ss and its partials; floats for a single (s, ω2), arrays otherwise."""
        pair = scalar_pair(slip_velocity, roller_speed)
        if pair is not None:
            s, w2 = pair
            tire_surface = self.roller_radius * w2 - s
            a, r = abs(s), abs(tire_surface)
            patch = _NAN_PARTIALS if (a == 0.0 and r == 0.0) else self._patch_partials(a, r, FLOAT)
            return _map_from_patch(
                patch, s, FLOAT.sign(tire_surface), self.roller_radius, self._sigma2, FLOAT
            )
        slips, w2s = np.broadcast_arrays(
            np.asarray(slip_velocity, dtype=float), np.asarray(roller_speed, dtype=float)
        )
        tire_surfaces = self.roller_radius * w2s - slips
        abs_slips, abs_tire = np.abs(slips), np.abs(tire_surfaces)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            patch = self._patch_partials(abs_slips, abs_tire, ARRAY)
            standstill = (abs_slips == 0.0) & (abs_tire == 0.0)
            if np.any(standstill):
                patch = PatchPartials._make(
                    np.where(standstill, math.nan, field) for field in patch
                )
        return _map_from_patch(
            patch, slips, np.sign(tire_surfaces), self.roller_radius, self._sigma2, ARRAY
        )

    def peak(self, roller_speed: float, direction: int) -> FrictionPeak:
        return find_peak(self, roller_speed, direction)

    def _hot_state(self, state: FloatArray) -> FrictionState:
        """The state as :meth:`rates` takes it fastest: a float for one-value states."""
        z = np.asarray(state, dtype=float).reshape(-1)
        if z.size != self.state_size:
            raise ValueError(
                f"{self.name} state must have {self.state_size} value(s), got {z.size}"
            )
        return float(z[0]) if self.state_size == 1 else z

    def state_derivative(
        self, state: FloatArray, slip_velocity: float, tire_speed: float
    ) -> FloatArray:
        return np.atleast_1d(
            np.asarray(
                self.rates(self._hot_state(state), slip_velocity, tire_speed)[0], dtype=float
            )
        )

    def friction_coefficient(
        self, state: FloatArray, slip_velocity: float, tire_speed: float
    ) -> float:
        return float(self.rates(self._hot_state(state), slip_velocity, tire_speed)[1])

    def _patch_value(self, a: Value, r: Value, ops: Ops) -> Value:
        """G(a, r) for a > 0 (or r > 0)."""
        raise NotImplementedError

    def _patch_partials(self, a: Value, r: Value, ops: Ops) -> PatchPartials:
        """G and its partials, away from standstill (a = r = 0)."""
        raise NotImplementedError
