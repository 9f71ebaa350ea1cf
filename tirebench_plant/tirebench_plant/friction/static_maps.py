"""Pseudo-static friction maps μ(λ): Burckhardt and Magic Formula, MODEL.md §3 items 4–5.

Both are μ = sgn(s)·f(|λ|)·h(v) with the signed slip ratio of MODEL.md §1,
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

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..kinematics import SLIP_RATIO_SPEED_FLOOR
from ..parameters import BurckhardtParameters, MagicFormulaParameters
from .base import FloatArray, FrictionModel, FrictionPeak, MapPartials
from .ops import ARRAY, FLOAT, Ops, is_scalar_pair
from .peak import find_peak

_EMPTY = np.zeros(0)


class _SlipRatioMap(FrictionModel):
    """μ = sgn(s)·f(|λ|)·h(R2|ω2|), shared chain rule and plant interface."""

    def __init__(
        self, tire_radius: float, roller_radius: float, slip_ratio_limit: float = 0.95
    ) -> None:
        self.tire_radius = float(tire_radius)
        self.roller_radius = float(roller_radius)
        self.slip_ratio_limit = float(slip_ratio_limit)

    # -- the curve: subclasses define f(l) and h(v) ---------------------------------
    def _curve(self, ratio: Any, ops: Ops) -> tuple[Any, Any, Any]:
        """f(l), f'(l), f''(l) for l = |λ| ≥ 0."""
        raise NotImplementedError

    def _speed_factor(self, speed: Any, ops: Ops) -> tuple[Any, Any, Any]:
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
        return self.rates(0.0, slip_velocity, tire_speed)[1]

    def rates(self, state, slip_velocity: float, tire_speed: float):  # noqa: ANN001, ANN201 - no state
        """(0, μ) in plain floats: the plant's hot path."""
        s = float(slip_velocity)
        return 0.0 * state, self._value(
            s, (s + self.tire_radius * float(tire_speed)) / self.roller_radius, FLOAT
        )

    def steady_map_scalar(self, slip_velocity: float, roller_speed: float) -> float:
        """μ_ss for one (s, ω2) as a float."""
        return self._value(float(slip_velocity), float(roller_speed), FLOAT)

    def _slip_ratio(self, s: Any, w2: Any, ops: Ops):  # noqa: ANN202 - tuple of float/array
        """|s|, v, sgn(ω2), D = max(v, r, v_eps) and ∂D/∂s, ∂D/∂ω2 (D is piecewise linear)."""
        r2 = self.roller_radius
        roller_surface = r2 * w2
        v = abs(roller_surface)
        r = abs(roller_surface - s)
        tire_direction = ops.sign(roller_surface - s)
        use_roller = (v >= r) & (v >= SLIP_RATIO_SPEED_FLOOR)
        use_tire = (r > v) & (r >= SLIP_RATIO_SPEED_FLOOR)
        d = ops.where(use_roller, v, ops.where(use_tire, r, SLIP_RATIO_SPEED_FLOOR))
        d_s = ops.where(use_tire, -tire_direction, 0.0)
        d_w = ops.where(
            use_roller, r2 * ops.sign(w2), ops.where(use_tire, r2 * tire_direction, 0.0)
        )
        return abs(s), v, ops.sign(w2), d, d_s, d_w

    def _value(self, s: Any, w2: Any, ops: Ops) -> Any:
        a, v, _, d, _, _ = self._slip_ratio(s, w2, ops)
        return ops.sign(s) * self._curve(a / d, ops)[0] * self._speed_factor(v, ops)[0]

    def steady_map(self, slip_velocity: ArrayLike, roller_speed: ArrayLike) -> FloatArray:
        """μ_ss(s, ω2); a float for a single (s, ω2), an array otherwise."""
        if is_scalar_pair(slip_velocity, roller_speed):
            return self._value(float(slip_velocity), float(roller_speed), FLOAT)
        s, w2 = np.broadcast_arrays(
            np.asarray(slip_velocity, dtype=float), np.asarray(roller_speed, dtype=float)
        )
        return self._value(s, w2, ARRAY)

    def steady_map_partials(self, slip_velocity: ArrayLike, roller_speed: ArrayLike) -> MapPartials:
        """μ_ss and its partials; floats for a single (s, ω2), arrays otherwise."""
        if is_scalar_pair(slip_velocity, roller_speed):
            return self._partials(float(slip_velocity), float(roller_speed), FLOAT)
        s, w2 = np.broadcast_arrays(
            np.asarray(slip_velocity, dtype=float), np.asarray(roller_speed, dtype=float)
        )
        return self._partials(s, w2, ARRAY)

    def _partials(self, s: Any, w2: Any, ops: Ops) -> MapPartials:
        a, v, roller_direction, d, d_s, d_w = self._slip_ratio(s, w2, ops)
        sign = ops.sign(s)
        f, f1, f2 = self._curve(a / d, ops)
        h, h_v, h_vv = self._speed_factor(v, ops)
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


class Burckhardt(_SlipRatioMap):
    """``burckhardt``: μ = sgn(s)·(C1(1 − e^{−C2|λ|}) − C3|λ|)·e^{−C4·v} (thesis (1.1))."""

    name = "burckhardt"

    def __init__(
        self,
        coefficients: BurckhardtParameters,
        tire_radius: float,
        roller_radius: float,
        slip_ratio_limit: float = 0.95,
    ) -> None:
        super().__init__(tire_radius, roller_radius, slip_ratio_limit)
        self.parameters = coefficients

    def _curve(self, ratio: Any, ops: Ops) -> tuple[Any, Any, Any]:
        c = self.parameters
        e = ops.exp(-c.c2 * ratio)
        return (
            -c.c1 * ops.expm1(-c.c2 * ratio) - c.c3 * ratio,
            c.c1 * c.c2 * e - c.c3,
            -c.c1 * c.c2 * c.c2 * e,
        )

    def _speed_factor(self, speed: Any, ops: Ops) -> tuple[Any, Any, Any]:
        c4 = self.parameters.c4
        h = ops.exp(-c4 * speed)
        return h, -c4 * h, c4 * c4 * h


class MagicFormula(_SlipRatioMap):
    """``magic_formula``: μ = sgn(s)·D·sin(C·atan(B|λ| − E(B|λ| − atan(B|λ|))))."""

    name = "magic_formula"

    def __init__(
        self,
        coefficients: MagicFormulaParameters,
        tire_radius: float,
        roller_radius: float,
        slip_ratio_limit: float = 0.95,
    ) -> None:
        super().__init__(tire_radius, roller_radius, slip_ratio_limit)
        self.parameters = coefficients

    def _curve(self, ratio: Any, ops: Ops) -> tuple[Any, Any, Any]:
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
