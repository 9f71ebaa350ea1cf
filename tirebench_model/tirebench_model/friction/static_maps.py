"""Pseudo-static friction maps μ(λ): Burckhardt and Magic Formula, docs/model.md §3 items 4–5.

Both are μ = sgn(s)·f(|λ|)·h(v) with the signed slip ratio of docs/model.md §1,
λ = s/D, D = max(R2|ω2|, R1|ω1|, v_eps), and v = R2|ω2| the roller surface
("vehicle") speed:

* ``burckhardt`` (thesis (1.1)): f = C1(1 − e^{−C2·l}) − C3·l, h = e^{−C4·v};
* ``magic_formula``: f = D·sin(C·atan(B·l − E(B·l − atan(B·l)))), h = 1.

They have no internal state: the plant uses the map directly.  Each formula
is written once for floats and arrays (:mod:`.ops`).  Partials in
(s, ω2) come from f', f'', h', h'' and those of l = |s|/D by the chain rule;
D is piecewise (R2|ω2| in braking, R1|ω1| = |R2ω2 − s| in traction), so the
maps are C¹ at s = 0 (both pieces have ∂l/∂s = 1/v there) and C² elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Generic, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from tirebench_params.ranges import Range, check_fields, non_negative, positive, raise_if

from ..kinematics import SLIP_RATIO_SPEED_FLOOR
from . import registry
from .base import (
    FloatArray,
    FrictionModel,
    FrictionPeak,
    FrictionRecord,
    FrictionState,
    MapPartials,
)
from .ops import ARRAY, FLOAT, Ops, Value, scalar_pair
from .peak import find_peak

_EMPTY = np.zeros(0)

#: A map's coefficient record (BurckhardtParameters, MagicFormulaParameters, a plugin's own).
CoefficientsT = TypeVar("CoefficientsT", bound=FrictionRecord)


@dataclass(frozen=True)
class BurckhardtParameters:
    """Burckhardt's pseudo-static map, docs/model.md §3 item 4, thesis (1.1).

    μ = sgn(s)·(c1·(1 − exp(−c2·|λ|)) − c3·|λ|)·exp(−c4·v).

    Attributes:
        c1: C1, maximum of the curve [-].
        c2: C2, shape of the rising branch [-].
        c3: C3, fall of the curve beyond the peak [-].
        c4: C4, speed (wetness) factor [s/m].
    """

    c1: float
    c2: float
    c3: float
    c4: float

    RANGES: ClassVar[dict[str, Range]] = {
        "c1": positive("C1", ""),
        "c2": positive("C2", ""),
        "c3": non_negative("C3", ""),
        "c4": non_negative("C4", "s/m"),
    }

    def problems(self, prefix: str = "friction.") -> list[str]:
        return check_fields(self, self.RANGES, prefix)

    def __post_init__(self) -> None:
        raise_if(self.problems())


@dataclass(frozen=True)
class MagicFormulaParameters:
    """Pacejka's Magic Formula, docs/model.md §3 item 5.

    μ = sgn(s)·D·sin(C·atan(B|λ| − E·(B|λ| − atan(B|λ|)))).

    Attributes:
        stiffness_factor: B [-].
        shape_factor: C [-].
        peak_factor: D [-].
        curvature_factor: E [-], E ≤ 1.
    """

    stiffness_factor: float
    shape_factor: float
    peak_factor: float
    curvature_factor: float

    RANGES: ClassVar[dict[str, Range]] = {
        "stiffness_factor": positive("B", ""),
        "shape_factor": Range("C", "", low=0.0, high=3.0, low_open=True),
        "peak_factor": positive("D", ""),
        "curvature_factor": Range("E", "", high=1.0),
    }

    def problems(self, prefix: str = "friction.") -> list[str]:
        return check_fields(self, self.RANGES, prefix)

    def __post_init__(self) -> None:
        raise_if(self.problems())


class SlipRatioMap(FrictionModel, Generic[CoefficientsT]):
    """μ = sgn(s)·f(|λ|)·h(R2|ω2|): the chain rule and plant interface every such map shares.

    A map of this form defines :meth:`curve` (f and its derivatives) and, if it
    depends on the roller surface speed, :meth:`speed_factor` (h); the rest —
    its coefficients (``parameters``), slip ratio, partials in (s, ω2), peak,
    the (empty) state — is here.
    """

    def __init__(
        self,
        coefficients: CoefficientsT,
        tire_radius: float,
        roller_radius: float,
        slip_ratio_limit: float = 0.95,
    ) -> None:
        self.parameters = coefficients
        self.tire_radius = float(tire_radius)
        self.roller_radius = float(roller_radius)
        self.slip_ratio_limit = float(slip_ratio_limit)

    # -- the curve: subclasses define f(l) and h(v) ---------------------------------
    def curve(self, ratio: Value, ops: Ops) -> tuple[Value, Value, Value]:
        """f(l), f'(l), f''(l) for l = |λ| ≥ 0."""
        raise NotImplementedError

    def speed_factor(self, speed: Value, ops: Ops) -> tuple[Value, Value, Value]:
        """h(v), h'(v), h''(v) for v = R2|ω2| ≥ 0 (default: no speed dependence)."""
        return 1.0 + 0.0 * speed, 0.0 * speed, 0.0 * speed

    # -- FrictionModel ---------------------------------------------------------------
    @property
    def state_size(self) -> int:
        return 0

    def steady_state(self, slip_velocity: float, tire_speed: float) -> FloatArray:
        return _EMPTY.copy()

    def state_derivative(
        self, state: FloatArray, slip_velocity: float, tire_speed: float
    ) -> FloatArray:
        return _EMPTY.copy()

    def friction_coefficient(
        self, state: FloatArray, slip_velocity: float, tire_speed: float
    ) -> float:
        s = float(slip_velocity)
        # FLOAT computes in Python floats; float() returns that float as it is (and tells mypy so).
        return float(
            self._value(s, (s + self.tire_radius * float(tire_speed)) / self.roller_radius, FLOAT)
        )

    def rates(
        self, state: FrictionState, slip_velocity: float, tire_speed: float
    ) -> tuple[FrictionState, float]:
        """(0, μ) in plain floats: the plant's hot path."""
        s = float(slip_velocity)
        return 0.0 * state, float(
            self._value(s, (s + self.tire_radius * float(tire_speed)) / self.roller_radius, FLOAT)
        )

    def steady_map_scalar(self, slip_velocity: float, roller_speed: float) -> float:
        """μ_ss for one (s, ω2) as a float."""
        return float(self._value(float(slip_velocity), float(roller_speed), FLOAT))

    # Value: a float with FLOAT, an array with ARRAY (the formulas are written once for both).
    def _slip_ratio(
        self, s: Value, w2: Value, ops: Ops
    ) -> tuple[Value, Value, Value, Value, Value, Value]:
        """|s|, v, sgn(ω2), D = max(v, r, v_eps) and ∂D/∂s, ∂D/∂ω2 (D is piecewise linear)."""
        r2 = self.roller_radius
        roller_surface = r2 * w2
        v = ops.absolute(roller_surface)
        r = ops.absolute(roller_surface - s)
        tire_direction = ops.sign(roller_surface - s)
        use_roller = (v >= r) & (v >= SLIP_RATIO_SPEED_FLOOR)
        use_tire = (r > v) & (r >= SLIP_RATIO_SPEED_FLOOR)
        d = ops.where(use_roller, v, ops.where(use_tire, r, SLIP_RATIO_SPEED_FLOOR))
        d_s = ops.where(use_tire, -tire_direction, 0.0)
        d_w = ops.where(
            use_roller, r2 * ops.sign(w2), ops.where(use_tire, r2 * tire_direction, 0.0)
        )
        return ops.absolute(s), v, ops.sign(w2), d, d_s, d_w

    def _value(self, s: Value, w2: Value, ops: Ops) -> Value:
        a, v, _, d, _, _ = self._slip_ratio(s, w2, ops)
        return ops.sign(s) * self.curve(a / d, ops)[0] * self.speed_factor(v, ops)[0]

    def steady_map(self, slip_velocity: ArrayLike, roller_speed: ArrayLike) -> FrictionState:
        """μ_ss(s, ω2); a float for a single (s, ω2), an array otherwise."""
        mu: FrictionState
        pair = scalar_pair(slip_velocity, roller_speed)
        if pair is not None:
            mu = self._value(*pair, FLOAT)
            return mu
        s, w2 = np.broadcast_arrays(
            np.asarray(slip_velocity, dtype=float), np.asarray(roller_speed, dtype=float)
        )
        mu = self._value(s, w2, ARRAY)
        return mu

    def steady_map_partials(self, slip_velocity: ArrayLike, roller_speed: ArrayLike) -> MapPartials:
        """μ_ss and its partials; floats for a single (s, ω2), arrays otherwise."""
        pair = scalar_pair(slip_velocity, roller_speed)
        if pair is not None:
            return self._partials(*pair, FLOAT)
        s, w2 = np.broadcast_arrays(
            np.asarray(slip_velocity, dtype=float), np.asarray(roller_speed, dtype=float)
        )
        return self._partials(s, w2, ARRAY)

    def _partials(self, s: Value, w2: Value, ops: Ops) -> MapPartials:
        a, v, roller_direction, d, d_s, d_w = self._slip_ratio(s, w2, ops)
        sign = ops.sign(s)
        f, f1, f2 = self.curve(a / d, ops)
        h, h_v, h_vv = self.speed_factor(v, ops)
        h_w = h_v * self.roller_radius * roller_direction
        h_ww = h_vv * self.roller_radius**2
        # l = a/D; "signed" forms σ·∂l/∂s etc. stay finite and correct at s = 0 (σ² = 1).
        d2, d3 = d * d, d * d * d
        signed_l_s = 1.0 / d - sign * a * d_s / d2
        l_w = -a * d_w / d2
        signed_l_ss = -2.0 * d_s / d2 + 2.0 * sign * a * d_s * d_s / d3
        signed_l_sw = -d_w / d2 + 2.0 * sign * a * d_s * d_w / d3
        l_ww = 2.0 * a * d_w * d_w / d3
        return MapPartials(
            mu=sign * f * h,
            d_slip=h * f1 * signed_l_s,
            d_roller_speed=sign * (h * f1 * l_w + f * h_w),
            d_slip_slip=h * (sign * f2 * signed_l_s**2 + f1 * signed_l_ss),
            d_slip_roller_speed=h_w * f1 * signed_l_s
            + h * (f2 * signed_l_s * l_w + f1 * signed_l_sw),
            d_roller_speed_roller_speed=sign
            * (h * (f2 * l_w * l_w + f1 * l_ww) + 2.0 * f1 * l_w * h_w + f * h_ww),
        )

    def peak(self, roller_speed: float, direction: int) -> FrictionPeak:
        return find_peak(self, roller_speed, direction)


class Burckhardt(SlipRatioMap[BurckhardtParameters]):
    """``burckhardt``: μ = sgn(s)·(C1(1 − e^{−C2|λ|}) − C3|λ|)·e^{−C4·v} (thesis (1.1))."""

    name = "burckhardt"

    def curve(self, ratio: Value, ops: Ops) -> tuple[Value, Value, Value]:
        c = self.parameters
        e = ops.exp(-c.c2 * ratio)
        return (
            -c.c1 * ops.expm1(-c.c2 * ratio) - c.c3 * ratio,
            c.c1 * c.c2 * e - c.c3,
            -c.c1 * c.c2 * c.c2 * e,
        )

    def speed_factor(self, speed: Value, ops: Ops) -> tuple[Value, Value, Value]:
        c4 = self.parameters.c4
        h = ops.exp(-c4 * speed)
        return h, -c4 * h, c4 * c4 * h


class MagicFormula(SlipRatioMap[MagicFormulaParameters]):
    """``magic_formula``: μ = sgn(s)·D·sin(C·atan(B|λ| − E(B|λ| − atan(B|λ|))))."""

    name = "magic_formula"

    def curve(self, ratio: Value, ops: Ops) -> tuple[Value, Value, Value]:
        p = self.parameters
        b, c, d, e = p.stiffness_factor, p.shape_factor, p.peak_factor, p.curvature_factor
        bl = b * ratio
        q = 1.0 + bl * bl
        theta = bl - e * (bl - ops.atan(bl))
        theta1 = b * (1.0 - e) + e * b / q
        theta2 = -2.0 * e * b**3 * ratio / (q * q)
        t = 1.0 + theta * theta
        angle = c * ops.atan(theta)
        angle1 = c * theta1 / t
        angle2 = c * (theta2 / t - 2.0 * theta * theta1 * theta1 / (t * t))
        sin, cos = ops.sin(angle), ops.cos(angle)
        return d * sin, d * cos * angle1, d * (cos * angle2 - sin * angle1 * angle1)


# ---------------------------------------------------------------------------
# registration (:mod:`.registry`): every coefficient is fitted, from the dry-road
# presets (docs/model.md §7).  As a controller map μ̂ (issue 5) the Magic Formula's
# shape factor is kept in [1, 2]: over |λ| ≤ 0.3 the plant's map (cdw1999 values)
# is still rising, and with C free the fit drifts to C → 0, D → ∞ (only the
# product C·D is then determined).

registry.register(
    registry.FrictionFamily(
        name="burckhardt",
        record=BurckhardtParameters,
        models={Burckhardt.name: Burckhardt},
        dynamic=False,
        fit=registry.FitSetup(
            quantities={
                "c1": registry.FitQuantity("C1", "", 1e-6, 10.0),
                "c2": registry.FitQuantity("C2", "", 1e-6, 1e3),
                "c3": registry.FitQuantity("C3", "", 0.0, 10.0),
                "c4": registry.FitQuantity("C4", "s/m", 0.0, 1.0),
            },
            default_free={("burckhardt", "static"): ("c1", "c2", "c3", "c4")},
            start_preset="burckhardt_dry_asphalt",
        ),
        perturbation=registry.Perturbation(keys=("c1", "c2", "c3")),
        map_fit=registry.MapFitSetup(
            start=(1.2801, 23.99, 0.52, 0.02),
            lower=(1e-6, 1e-6, 0.0, 0.0),
            upper=(10.0, 1e3, 10.0, 1.0),
        ),
    )
)
registry.register(
    registry.FrictionFamily(
        name="magic_formula",
        record=MagicFormulaParameters,
        models={MagicFormula.name: MagicFormula},
        dynamic=False,
        fit=registry.FitSetup(
            quantities={
                "stiffness_factor": registry.FitQuantity("B", "", 1e-6, 1e3),
                "shape_factor": registry.FitQuantity("C", "", 1e-3, 3.0),
                "peak_factor": registry.FitQuantity("D", "", 1e-6, 10.0),
                "curvature_factor": registry.FitQuantity("E", "", -50.0, 1.0),
            },
            default_free={
                ("magic_formula", "static"): (
                    "stiffness_factor",
                    "shape_factor",
                    "peak_factor",
                    "curvature_factor",
                )
            },
            start_preset="magic_formula_dry",
        ),
        perturbation=registry.Perturbation(
            keys=("stiffness_factor", "shape_factor", "peak_factor", "curvature_factor")
        ),
        map_fit=registry.MapFitSetup(
            start=(10.0, 1.9, 1.0, 0.97),
            lower=(1e-6, 1.0, 1e-6, -50.0),
            upper=(1e3, 2.0, 10.0, 1.0),
        ),
    )
)
