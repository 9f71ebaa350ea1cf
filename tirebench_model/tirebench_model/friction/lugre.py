"""The LuGre friction models of docs/model.md §3 items 1–3.

All three share the Stribeck curve (thesis (3.11))

    g(s) = μ_c + (μ_s − μ_c)·exp(−|s/v_s|^α)

and a steady-state map of the form μ_ss = sgn(s)·G(|s|, r) + σ2·s, where
r = R1|ω1| is the tire surface speed [m/s] and G is the "patch function" of
each model:

* ``lugre_lumped`` (thesis (3.9)–(3.11)): G = g(a).  The map jumps at s = 0
  (Coulomb-like), its slope is unbounded there for α < 1, so its partials are
  defined only away from s = 0.
* ``lugre_lumped_rolling`` (average lumped model with the rolling term the
  thesis drops): z_ss = s/(σ0|s|/g + κr), so G = a/(a/g + (κ/σ0)·r).
* ``lugre_distributed`` (transport along the patch, **[fix]** of (3.6)):
  G = g·(1 − E(L_c/Z)), Z = r·g/(σ0·a) (see :mod:`.contact_patch`).

The map is written in (s, ω2) with ω1 = (R2ω2 − s)/R1 substituted (so
r = |R2ω2 − s|); the partials follow from those of G by the chain rule in
:func:`_map_from_patch`.  Every formula is arranged so that nothing divides
by a = |s| where the limit a → 0 is finite: the Stribeck curve enters only
through g, A = a·g'(a) and A2 = a²·g''(a), all bounded at a = 0.

Each formula is written once for numpy arrays and for plain floats
(:mod:`.ops`): a single (s, ω2) — the controller's and the stateless plant's
case — is evaluated with the math module, an array with numpy.  At
standstill (s = 0 and ω1 = 0) the rolling and distributed maps are not
differentiable; their partials there are NaN.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from typing import ClassVar, NamedTuple, cast

import numpy as np
from numpy.typing import ArrayLike

from tirebench_params.ranges import (
    ParameterWarning,
    Range,
    check_fields,
    non_negative,
    positive,
    raise_if,
)

from . import registry
from .base import FloatArray, FrictionModel, FrictionPeak, FrictionState, MapPartials
from .contact_patch import ContactPatch
from .ops import ARRAY, FLOAT, Ops, Value, is_scalar_pair
from .peak import find_peak

#: Normal-load distributions w(ζ) over the contact patch (distributed model).
LOAD_DISTRIBUTIONS = ("uniform", "trapezoidal")


@dataclass(frozen=True)
class LuGreParameters:
    """LuGre friction parameters, docs/model.md §3 (thesis Table 3.1, (3.9)–(3.11)).

    Attributes:
        bristle_stiffness: σ0, normalised bristle stiffness [1/m].
        bristle_damping: σ1, normalised bristle damping [s/m].
        viscous_friction: σ2, normalised viscous friction [s/m] (< 0 warns).
        coulomb_friction: μ_c, Coulomb (sliding) friction coefficient [-].
        static_friction: μ_s, static friction coefficient [-], μ_s ≥ μ_c.
        stribeck_velocity: v_s, Stribeck velocity [m/s].
        stribeck_exponent: α, exponent of the Stribeck curve g(s) [-].
        patch_length: L_c, contact patch length [m] (distributed model).
        rolling_coefficient: κ, rolling term of the lumped-rolling model [1/m]
            (usual value 7/(6·L_c)).
        cell_count: N, number of contact patch cells (distributed model).
        load_distribution: normal-load distribution w(ζ) over the patch,
            ``"uniform"`` or ``"trapezoidal"``.
        trapezoid_ramp_fraction: length of each linear ramp of the
            trapezoidal distribution as a fraction of L_c (0.5 = triangle).
    """

    bristle_stiffness: float
    bristle_damping: float
    viscous_friction: float
    coulomb_friction: float
    static_friction: float
    stribeck_velocity: float
    stribeck_exponent: float
    patch_length: float
    rolling_coefficient: float
    cell_count: int
    load_distribution: str
    trapezoid_ramp_fraction: float

    RANGES: ClassVar[dict[str, Range]] = {
        "bristle_stiffness": positive("σ0", "1/m"),
        "bristle_damping": non_negative("σ1", "s/m"),
        "viscous_friction": Range("σ2", "s/m"),
        "coulomb_friction": non_negative("μ_c", ""),
        "static_friction": positive("μ_s", ""),
        "stribeck_velocity": positive("v_s", "m/s"),
        "stribeck_exponent": Range("α", "", low=0.0, high=2.0, low_open=True),
        "patch_length": positive("L_c", "m"),
        "rolling_coefficient": non_negative("κ", "1/m"),
        "cell_count": Range("N", "", low=1, high=100000, integer=True),
        "trapezoid_ramp_fraction": Range("ramp fraction", "", low=0.0, high=0.5, low_open=True),
    }

    def problems(self, prefix: str = "friction.") -> list[str]:
        found = check_fields(self, self.RANGES, prefix)
        if self.load_distribution not in LOAD_DISTRIBUTIONS:
            found.append(
                f"'{prefix}load_distribution' = {self.load_distribution!r} is not one of "
                f"{LOAD_DISTRIBUTIONS}"
            )
        if not found and self.coulomb_friction > self.static_friction:
            found.append(
                f"'{prefix}coulomb_friction' (μ_c) = {self.coulomb_friction!r} exceeds "
                f"'{prefix}static_friction' (μ_s) = {self.static_friction!r}; allowed: μ_c ≤ μ_s"
            )
        return found

    def __post_init__(self) -> None:
        raise_if(self.problems())
        object.__setattr__(self, "cell_count", int(self.cell_count))


def stribeck_curve(
    slip_speed: Value, lugre: LuGreParameters, ops: Ops = ARRAY
) -> tuple[Value, Value, Value]:
    """g(a), A = a·dg/da and A2 = a²·d²g/da² at a = |s| ≥ 0 (thesis (3.11)).

    With u = (a/v_s)^α: g = μ_c + Δ·e^{−u}, A = −Δ·α·u·e^{−u},
    A2 = A·(α(1 − u) − 1), Δ = μ_s − μ_c.
    """
    u = (slip_speed / lugre.stribeck_velocity) ** lugre.stribeck_exponent
    decay = (lugre.static_friction - lugre.coulomb_friction) * ops.exp(-u)
    scaled_d1 = -lugre.stribeck_exponent * u * decay
    scaled_d2 = scaled_d1 * (lugre.stribeck_exponent * (1.0 - u) - 1.0)
    return lugre.coulomb_friction + decay, scaled_d1, scaled_d2


class _PatchPartials(NamedTuple):
    """G(a, r) and its partials in a = |s| [m/s] and r = R1|ω1| [m/s]."""

    value: Value
    a: Value
    r: Value
    aa: Value
    ar: Value
    rr: Value


def _map_from_patch(
    patch: _PatchPartials,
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


_NAN_PARTIALS = _PatchPartials(*([math.nan] * 6))


class _LuGreModel(FrictionModel):
    """Shared geometry, Stribeck curve and steady-state map machinery."""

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

    def stribeck(self, slip_velocity: float) -> float:
        """g(s) for one slip value (the plant's hot path uses math, not numpy)."""
        return self._mu_c + self._delta * math.exp(
            -((abs(slip_velocity) * self._inv_vs) ** self._alpha)
        )

    def steady_map(self, slip_velocity: ArrayLike, roller_speed: ArrayLike) -> FrictionState:
        """μ_ss(s, ω2); a float for a single (s, ω2), an array otherwise."""
        if is_scalar_pair(slip_velocity, roller_speed):
            # is_scalar_pair: both are single numbers (the casts only tell mypy so).
            s = float(cast(float, slip_velocity))
            r = abs(self.roller_radius * float(cast(float, roller_speed)) - s)
            if s == 0.0:
                return 0.0
            return math.copysign(self._patch_value(abs(s), r, FLOAT), s) + self._sigma2 * s
        slips, w2 = np.broadcast_arrays(
            np.asarray(slip_velocity, dtype=float), np.asarray(roller_speed, dtype=float)
        )
        a, rs = np.abs(slips), np.abs(self.roller_radius * w2 - slips)
        with np.errstate(divide="ignore", invalid="ignore"):
            value = self._patch_value(a, rs, ARRAY)
        mu: FloatArray = np.where(a == 0.0, 0.0, np.sign(slips) * value) + self._sigma2 * slips
        return mu

    def steady_map_scalar(self, slip_velocity: float, roller_speed: float) -> float:
        """μ_ss for one (s, ω2) as a float (the stateless plant's hot path)."""
        return float(self.steady_map(float(slip_velocity), float(roller_speed)))

    def steady_map_partials(self, slip_velocity: ArrayLike, roller_speed: ArrayLike) -> MapPartials:
        """μ_ss and its partials; floats for a single (s, ω2), arrays otherwise."""
        if is_scalar_pair(slip_velocity, roller_speed):
            # is_scalar_pair: both are single numbers (the casts only tell mypy so).
            s = float(cast(float, slip_velocity))
            tire_surface = self.roller_radius * float(cast(float, roller_speed)) - s
            a, r = abs(s), abs(tire_surface)
            patch = _NAN_PARTIALS if (a == 0.0 and r == 0.0) else self._patch_partials(a, r, FLOAT)
            return _map_from_patch(
                patch, s, FLOAT.sign(tire_surface), self.roller_radius, self._sigma2, FLOAT
            )
        slips, w2 = np.broadcast_arrays(
            np.asarray(slip_velocity, dtype=float), np.asarray(roller_speed, dtype=float)
        )
        tire_surfaces = self.roller_radius * w2 - slips
        abs_slips, abs_tire = np.abs(slips), np.abs(tire_surfaces)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            patch = self._patch_partials(abs_slips, abs_tire, ARRAY)
            standstill = (abs_slips == 0.0) & (abs_tire == 0.0)
            if np.any(standstill):
                patch = _PatchPartials._make(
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

    def _patch_partials(self, a: Value, r: Value, ops: Ops) -> _PatchPartials:
        """G and its partials, away from standstill (a = r = 0)."""
        raise NotImplementedError


class LuGreLumped(_LuGreModel):
    """``lugre_lumped``: the thesis's lumped LuGre model, (3.9)–(3.11).

        dz/dt = s − σ0·|s|·z/g(s)
        μ     = σ0·z + σ1·dz/dt + σ2·s

    State: the bristle deflection z [m] (one value).  Steady state
    μ_ss = sgn(s)·g(s) + σ2·s: discontinuous at s = 0, so the map's partials
    are defined only for s ≠ 0 (NaN/∞ at s = 0) and slip inversion is
    degenerate (docs/model.md §4).
    """

    name = "lugre_lumped"
    continuous_map = False

    @property
    def state_size(self) -> int:
        return 1

    def steady_state(self, slip_velocity: float, tire_speed: float) -> FloatArray:
        # Every z is at rest when s = 0; z = 0 is the unloaded bristle.
        s = slip_velocity
        return np.array([math.copysign(self.stribeck(s), s) / self._sigma0 if s else 0.0])

    def rates(
        self, state: FrictionState, slip_velocity: float, tire_speed: float
    ) -> tuple[FrictionState, float]:
        """(dz/dt, μ) for z given as a float or a one-element array (same type back)."""
        s = slip_velocity
        dz = s - self._sigma0 * abs(s) * state / self.stribeck(s)
        mu = self._sigma0 * state + self._sigma1 * dz + self._sigma2 * s
        # μ has z's type: a float from the plant and state_derivative, which pass one-value
        # states as floats (the cast only tells mypy so).
        return dz, cast(float, mu)

    def _patch_value(self, a: Value, r: Value, ops: Ops) -> Value:
        return stribeck_curve(a, self.parameters, ops)[0]

    def _patch_partials(self, a: Value, r: Value, ops: Ops) -> _PatchPartials:
        g, scaled_d1, scaled_d2 = stribeck_curve(a, self.parameters, ops)
        zero = 0.0 * g
        if ops is FLOAT and a == 0.0:  # the jump: no derivative at s = 0 (arrays get 0/0 = NaN too)
            return _PatchPartials(g, math.nan, zero, math.nan, zero, zero)
        return _PatchPartials(g, scaled_d1 / a, zero, scaled_d2 / (a * a), zero, zero)


class LuGreLumpedRolling(_LuGreModel):
    """``lugre_lumped_rolling``: average lumped tire model with the rolling term.

        dz/dt = s − σ0·|s|·z/g(s) − κ·R1·|ω1|·z
        μ     = σ0·z + σ1·dz/dt + σ2·s

    Steady state z_ss = s/(σ0|s|/g(s) + κR1|ω1|) (docs/model.md §3 item 2), a map
    that is C¹ at s = 0 with slope σ0/(κ·r) + σ2 (r = R1|ω1|).
    """

    name = "lugre_lumped_rolling"

    def __init__(
        self,
        lugre: LuGreParameters,
        tire_radius: float,
        roller_radius: float,
        slip_ratio_limit: float = 0.95,
    ) -> None:
        super().__init__(lugre, tire_radius, roller_radius, slip_ratio_limit)
        self._kappa = lugre.rolling_coefficient

    @property
    def state_size(self) -> int:
        return 1

    def steady_state(self, slip_velocity: float, tire_speed: float) -> FloatArray:
        s = slip_velocity
        if s == 0.0:
            return np.array([0.0])
        g = self.stribeck(s)
        return np.array(
            [s * g / (self._sigma0 * abs(s) + self._kappa * self.tire_radius * abs(tire_speed) * g)]
        )

    def rates(
        self, state: FrictionState, slip_velocity: float, tire_speed: float
    ) -> tuple[FrictionState, float]:
        """(dz/dt, μ) for z given as a float or a one-element array (same type back)."""
        s = slip_velocity
        relaxation = self._sigma0 * abs(s) / self.stribeck(
            s
        ) + self._kappa * self.tire_radius * abs(tire_speed)
        dz = s - relaxation * state
        mu = self._sigma0 * state + self._sigma1 * dz + self._sigma2 * s
        # μ has z's type: a float from the plant and state_derivative, which pass one-value
        # states as floats (the cast only tells mypy so).
        return dz, cast(float, mu)

    def _patch_value(self, a: Value, r: Value, ops: Ops) -> Value:
        g = stribeck_curve(a, self.parameters, ops)[0]
        return a / (a / g + (self._kappa / self._sigma0) * r)

    def _patch_partials(self, a: Value, r: Value, ops: Ops) -> _PatchPartials:
        # G = a/D with D = u + c·r, u = a/g, c = κ/σ0.  a·u'' is bounded at a = 0.
        g, scaled_d1, scaled_d2 = stribeck_curve(a, self.parameters, ops)
        c = self._kappa / self._sigma0
        u = a / g
        u_a = (g - scaled_d1) / (g * g)
        a_u_aa = (-2.0 * scaled_d1 - scaled_d2) / (g * g) + 2.0 * scaled_d1 * scaled_d1 / g**3
        d = u + c * r
        d2, d3 = d * d, d * d * d
        return _PatchPartials(
            value=a / d,
            a=1.0 / d - a * u_a / d2,
            r=-a * c / d2,
            aa=-2.0 * u_a / d2 - a_u_aa / d2 + 2.0 * a * u_a * u_a / d3,
            ar=-c / d2 + 2.0 * a * c * u_a / d3,
            rr=2.0 * a * c * c / d3,
        )


class LuGreDistributed(_LuGreModel):
    """``lugre_distributed``: bristles transported through the contact patch.

        ∂z/∂t + R1|ω1|·∂z/∂ζ = s − σ0·|s|·z/g(s),   z(0, t) = 0
        μ = ∫(σ0·z + σ1·∂z/∂t)·w(ζ) dζ + σ2·s

    (docs/model.md §3 item 3; the transport term is the **[fix]** of thesis (3.6).)

    Plant state: the nodal deflections z_j at ζ_j = j·L_c/N, j = 1…N, of the
    reference discretisation: first-order upwind in ζ (z_0 = 0) and the
    trapezoid rule for the patch integral.  Its steady state converges to the
    closed form at first order in 1/N; :meth:`steady_state` is the exact
    steady state of the discretised model, :meth:`steady_map` the closed form
    of the continuum model (uniform or trapezoidal load, see
    :mod:`.contact_patch`).
    """

    name = "lugre_distributed"

    def __init__(
        self,
        lugre: LuGreParameters,
        tire_radius: float,
        roller_radius: float,
        slip_ratio_limit: float = 0.95,
    ) -> None:
        super().__init__(lugre, tire_radius, roller_radius, slip_ratio_limit)
        self.patch = ContactPatch(
            lugre.patch_length, lugre.load_distribution, lugre.trapezoid_ramp_fraction
        )
        self.cell_count = lugre.cell_count
        self.cell_length = lugre.patch_length / lugre.cell_count
        self.node_positions = np.arange(1, self.cell_count + 1) * self.cell_length
        self.weights = self.patch.nodal_weights(self.cell_count)
        self._upwind = np.empty(self.cell_count)
        self._k = self._sigma0 * lugre.patch_length

    @property
    def state_size(self) -> int:
        return self.cell_count

    def steady_state(self, slip_velocity: float, tire_speed: float) -> FloatArray:
        """Exact steady state of the upwind scheme: z_j = (s/β)(1 − ρ^j).

        β = σ0|s|/g(s) [1/s], ρ = c/(c + β), c = R1|ω1|/Δζ [1/s].
        """
        s = slip_velocity
        if s == 0.0:
            return np.zeros(self.cell_count)
        beta = self._sigma0 * abs(s) / self.stribeck(s)
        c = self.tire_radius * abs(tire_speed) / self.cell_length
        if c == 0.0:
            return np.full(self.cell_count, s / beta)
        j = np.arange(1, self.cell_count + 1)
        deflections: FloatArray = (s / beta) * -np.expm1(-j * math.log1p(beta / c))
        return deflections

    def rates(
        self, state: FrictionState, slip_velocity: float, tire_speed: float
    ) -> tuple[FrictionState, float]:
        """(dz/dt, μ) for the nodal deflections (semi-discrete upwind scheme)."""
        # The distributed model's state is its N nodal deflections, an array (the plant passes
        # arrays for states of more than one value; the cast only tells mypy so).
        state = cast(FloatArray, state)
        s = slip_velocity
        beta = self._sigma0 * abs(s) / self.stribeck(s)
        c = self.tire_radius * abs(tire_speed) / self.cell_length
        upwind = self._upwind
        upwind[0] = state[0]
        np.subtract(state[1:], state[:-1], out=upwind[1:])
        dz = (s - beta * state) - c * upwind
        weights = self.weights
        mu = (
            self._sigma0 * float(weights @ state)
            + self._sigma1 * float(weights @ dz)
            + self._sigma2 * s
        )
        return dz, mu

    def _patch_value(self, a: Value, r: Value, ops: Ops) -> Value:
        # x = k·a/(r·g) = L_c/Z; x ≥ 1: G = g·(1 − E(Z)); x < 1: G = k·a/(2r) + g·x²·p(x).
        g = stribeck_curve(a, self.parameters, ops)[0]
        k = self._k
        short = (k * a >= r * g) & (a > 0.0)
        z = r * g / (self._sigma0 * ops.where(short, a, 1.0))
        value_short = g * (1.0 - self.patch.transform_in_length(ops.where(short, z, 0.0), ops)[0])
        r_l = ops.where(short, 1.0, r)
        x = ops.where(short, 0.0, k * a / (r_l * g))
        value_long = k * a / (2.0 * r_l) + g * x * x * self.patch.remainder_series(x, ops)[0]
        return ops.where(short, value_short, value_long)

    def _patch_partials(self, a: Value, r: Value, ops: Ops) -> _PatchPartials:
        g, scaled_d1, scaled_d2 = stribeck_curve(a, self.parameters, ops)
        k, sigma0 = self._k, self._sigma0
        u = a / g
        u_a = (g - scaled_d1) / (g * g)
        a_u_aa = (-2.0 * scaled_d1 - scaled_d2) / (g * g) + 2.0 * scaled_d1 * scaled_d1 / g**3
        short = (k * a >= r * g) & (a > 0.0)

        # x ≥ 1: G = g·F(Z), F = 1 − E(Z), Z = r/(σ0·u); here a > 0.
        a_s = ops.where(short, a, 1.0)
        u_s = ops.where(short, u, 1.0)
        z = r / (sigma0 * u_s)
        e, e_z, e_zz = self.patch.transform_in_length(ops.where(short, z, 0.0), ops)
        f, f_z, f_zz = 1.0 - e, -e_z, -e_zz
        g_a, g_aa = scaled_d1 / a_s, scaled_d2 / (a_s * a_s)
        u_aa = a_u_aa / a_s
        z_a = -z * u_a / u_s
        z_aa = z * (2.0 * u_a * u_a / (u_s * u_s) - u_aa / u_s)
        z_r = 1.0 / (sigma0 * u_s)
        z_ar = -u_a / (sigma0 * u_s * u_s)
        short_patch = _PatchPartials(
            value=g * f,
            a=g_a * f + g * f_z * z_a,
            r=g * f_z * z_r,
            aa=g_aa * f + 2.0 * g_a * f_z * z_a + g * (f_zz * z_a * z_a + f_z * z_aa),
            ar=g_a * f_z * z_r + g * (f_zz * z_a * z_r + f_z * z_ar),
            rr=g * f_zz * z_r * z_r,
        )

        # x < 1: G = k·a/(2r) + g·x²·p(x), x = k·u/r; every term bounded at a = 0.
        r_l = ops.where(short, 1.0, r)
        x = ops.where(short, 0.0, k * u / r_l)
        p, p1, p2 = self.patch.remainder_series(x, ops)
        rem_d1 = 2.0 * x * p + x * x * p1  # φ2'
        rem_d2 = 2.0 * p + 4.0 * x * p1 + x * x * p2  # φ2''
        rem_d1_over_x = 2.0 * p + x * p1
        x_over_a = k / (r_l * g)
        x_a = k * u_a / r_l
        a_x_aa = k * a_u_aa / r_l
        x_r = -x / r_l
        x_ar = -x_a / r_l
        long_patch = _PatchPartials(
            value=k * a / (2.0 * r_l) + g * x * x * p,
            a=k / (2.0 * r_l) + scaled_d1 * x * p * x_over_a + g * rem_d1 * x_a,
            r=-k * a / (2.0 * r_l * r_l) + g * rem_d1 * x_r,
            aa=(
                scaled_d2 * p * x_over_a * x_over_a
                + 2.0 * scaled_d1 * rem_d1_over_x * x_over_a * x_a
                + g * rem_d2 * x_a * x_a
                + g * rem_d1_over_x * x_over_a * a_x_aa
            ),
            ar=(
                -k / (2.0 * r_l * r_l)
                - scaled_d1 * rem_d1_over_x * x_over_a * x / r_l
                + g * rem_d2 * x_a * x_r
                + g * rem_d1 * x_ar
            ),
            rr=k * a / r_l**3 + g * (rem_d2 * x * x + 2.0 * x * rem_d1) / (r_l * r_l),
        )
        return _PatchPartials._make(
            ops.where(short, x_short, x_long)
            for x_short, x_long in zip(short_patch, long_patch, strict=True)
        )


# ---------------------------------------------------------------------------
# registration (:mod:`.registry`)

#: The Stribeck level and slope every LuGre model's map determines (μ_c, μ_s − μ_c).
STATIC_EXCESS = "static_excess"
_STRIBECK = ("coulomb_friction", STATIC_EXCESS)


def _fit_values(record: registry.FrictionRecord) -> dict[str, float]:
    """The record's fields plus the fit coordinates of the Stribeck curve.

    μ_s ≥ μ_c becomes a box bound by fitting the excess Δμ = μ_s − μ_c ≥ 0
    (identification's ``model_parameters``); slope and curvature of g are
    reported beside it.
    """
    assert isinstance(record, LuGreParameters)
    values: dict[str, float] = dataclasses.asdict(record)
    excess = record.static_friction - record.coulomb_friction
    values[STATIC_EXCESS] = excess
    values["stribeck_slope"] = excess * record.stribeck_velocity**-record.stribeck_exponent
    values["stribeck_curvature"] = excess * record.stribeck_velocity ** (
        -2.0 * record.stribeck_exponent
    )
    return values


_FIELDS = tuple(f.name for f in dataclasses.fields(LuGreParameters))


def _from_fit_values(values: dict[str, float]) -> LuGreParameters:
    """The record for fit coordinates (μ_s = μ_c + Δμ)."""
    values = {**values, "static_friction": values["coulomb_friction"] + values[STATIC_EXCESS]}
    return LuGreParameters(**{k: v for k, v in values.items() if k in _FIELDS})  # type: ignore[arg-type]


def _warn_if_questionable(record: registry.FrictionRecord, prefix: str) -> None:
    assert isinstance(record, LuGreParameters)
    if record.viscous_friction < 0.0:
        warnings.warn(
            f"'{prefix}viscous_friction' (σ2) = {record.viscous_friction} < 0: viscous friction "
            "that falls with slip (the thesis's sign slip, docs/model.md §3); kept as given",
            ParameterWarning,
            stacklevel=4,
        )


registry.register(
    registry.FrictionFamily(
        name="lugre",
        record=LuGreParameters,
        models={cls.name: cls for cls in (LuGreLumped, LuGreLumpedRolling, LuGreDistributed)},
        dynamic=True,
        validate=_warn_if_questionable,
        fit=registry.FitSetup(
            quantities={
                "bristle_stiffness": registry.FitQuantity("σ0", "1/m", 1e-2, 1e5),
                "bristle_damping": registry.FitQuantity("σ1", "s/m", 0.0, 1e3),
                "viscous_friction": registry.FitQuantity("σ2", "s/m", -1.0, 1.0),
                "coulomb_friction": registry.FitQuantity("μ_c", "", 0.0, 5.0),
                STATIC_EXCESS: registry.FitQuantity("μ_s − μ_c", "", 0.0, 5.0),
                "stribeck_velocity": registry.FitQuantity("v_s", "m/s", 1e-3, 1e3),
                "stribeck_exponent": registry.FitQuantity("α", "", 0.05, 2.0),
                "patch_length": registry.FitQuantity("L_c", "m", 1e-3, 10.0),
                "rolling_coefficient": registry.FitQuantity("κ", "1/m", 0.0, 1e4),
            },
            default_free={
                ("lugre_lumped", "static"): _STRIBECK,
                ("lugre_lumped_rolling", "static"): ("bristle_stiffness", *_STRIBECK),
                ("lugre_distributed", "static"): ("bristle_stiffness", *_STRIBECK),
                ("lugre_lumped", "dynamic"): ("bristle_stiffness", "bristle_damping", *_STRIBECK),
                ("lugre_lumped_rolling", "dynamic"): (
                    "bristle_stiffness",
                    "bristle_damping",
                    "rolling_coefficient",
                    *_STRIBECK,
                ),
                ("lugre_distributed", "dynamic"): (
                    "bristle_stiffness",
                    "bristle_damping",
                    *_STRIBECK,
                ),
            },
            not_in_steady_state={
                "lugre_lumped": frozenset(
                    {"bristle_stiffness", "bristle_damping", "rolling_coefficient", "patch_length"}
                ),
                "lugre_lumped_rolling": frozenset({"bristle_damping", "patch_length"}),
                "lugre_distributed": frozenset({"bristle_damping", "rolling_coefficient"}),
            },
            start_preset="cdw1999",
            to_fit_values=_fit_values,
            from_fit_values=_from_fit_values,
        ),
    )
)
