"""``lugre_lumped_rolling``: the lumped LuGre model with the rolling term, docs/model.md §3 item 2.

The average lumped tire model of Canudas de Wit et al., with the rolling term
κ·R1|ω1|·z that the thesis drops.
"""

from __future__ import annotations

from typing import cast

import numpy as np

from ..base import FloatArray, FrictionState, StateStiffness
from ..ops import Ops, Value
from .parameters import LuGreParameters, stribeck_curve
from .steady_map import LuGreModel, PatchPartials


class LuGreLumpedRolling(LuGreModel):
    """``lugre_lumped_rolling``: average lumped tire model with the rolling term.

        dz/dt = s − σ0·|s|·z/g(s) − κ·R1·|ω1|·z
        μ     = σ0·z + σ1·dz/dt + σ2·s

    Steady state z_ss = s/(σ0|s|/g(s) + κR1|ω1|) (docs/model.md §3 item 2), so
    G = a/(a/g + (κ/σ0)·r): a map that is C¹ at s = 0 with slope σ0/(κ·r) + σ2
    (r = R1|ω1|).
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
        self.rolling_coefficient = lugre.rolling_coefficient

    def steady_state(self, slip_velocity: float, tire_speed: float) -> FloatArray:
        s = slip_velocity
        if s == 0.0:
            return np.array([0.0])
        g = self.stribeck(s)
        kappa = self.rolling_coefficient
        return np.array(
            [s * g / (self._sigma0 * abs(s) + kappa * self.tire_radius * abs(tire_speed) * g)]
        )

    def state_stiffness(self, slip_velocity: float, tire_speed: float) -> StateStiffness:
        """σ1 + σ2 and the relaxation σ0|s|/g(s) + κ·R1|ω1| (a lumped state: no transport)."""
        s = slip_velocity
        relaxation = self._sigma0 * abs(s) / self.stribeck(s)
        relaxation += self.rolling_coefficient * self.tire_radius * abs(tire_speed)
        return StateStiffness(self._sigma1 + self._sigma2, relaxation, 0.0)

    def rates(
        self, state: FrictionState, slip_velocity: float, tire_speed: float
    ) -> tuple[FrictionState, float]:
        """(dz/dt, μ) for z given as a float or a one-element array (same type back)."""
        s = slip_velocity
        relaxation = self._sigma0 * abs(s) / self.stribeck(
            s
        ) + self.rolling_coefficient * self.tire_radius * abs(tire_speed)
        dz = s - relaxation * state
        mu = self._sigma0 * state + self._sigma1 * dz + self._sigma2 * s
        # μ has z's type: a float from the plant and state_derivative, which pass one-value
        # states as floats (the cast only tells mypy so).
        return dz, cast(float, mu)

    def _patch_value(self, a: Value, r: Value, ops: Ops) -> Value:
        g = stribeck_curve(a, self.parameters, ops)[0]
        return a / (a / g + (self.rolling_coefficient / self._sigma0) * r)

    def _patch_partials(self, a: Value, r: Value, ops: Ops) -> PatchPartials:
        # G = a/D with D = u + c·r, u = a/g, c = κ/σ0.  a·u'' is bounded at a = 0.
        g, scaled_d1, scaled_d2 = stribeck_curve(a, self.parameters, ops)
        c = self.rolling_coefficient / self._sigma0
        u = a / g
        u_a = (g - scaled_d1) / (g * g)
        a_u_aa = (-2.0 * scaled_d1 - scaled_d2) / (g * g) + 2.0 * scaled_d1 * scaled_d1 / g**3
        d = u + c * r
        d2, d3 = d * d, d * d * d
        return PatchPartials(
            value=a / d,
            a=1.0 / d - a * u_a / d2,
            r=-a * c / d2,
            aa=-2.0 * u_a / d2 - a_u_aa / d2 + 2.0 * a * u_a * u_a / d3,
            ar=-c / d2 + 2.0 * a * c * u_a / d3,
            rr=2.0 * a * c * c / d3,
        )
