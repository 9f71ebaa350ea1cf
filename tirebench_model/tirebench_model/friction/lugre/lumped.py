"""``lugre_lumped``: the thesis's lumped LuGre model, docs/model.md §3 item 1 ((3.9)–(3.11))."""

from __future__ import annotations

import math
from typing import cast

import numpy as np

from ..base import FloatArray, FrictionState
from ..ops import FLOAT, Ops, Value
from .parameters import stribeck_curve
from .steady_map import LuGreModel, PatchPartials


class LuGreLumped(LuGreModel):
    """``lugre_lumped``: the thesis's lumped LuGre model, (3.9)–(3.11).

        dz/dt = s − σ0·|s|·z/g(s)
        μ     = σ0·z + σ1·dz/dt + σ2·s

    State: the bristle deflection z [m] (one value).  Steady state
    μ_ss = sgn(s)·g(s) + σ2·s, G = g(a): discontinuous at s = 0 (Coulomb-like),
    its slope unbounded there for α < 1, so the map's partials are defined only
    for s ≠ 0 (NaN/∞ at s = 0) and slip inversion is degenerate (docs/model.md §4).
    """

    name = "lugre_lumped"
    continuous_map = False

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

    def _patch_partials(self, a: Value, r: Value, ops: Ops) -> PatchPartials:
        g, scaled_d1, scaled_d2 = stribeck_curve(a, self.parameters, ops)
        zero = 0.0 * g
        if ops is FLOAT and a == 0.0:  # the jump: no derivative at s = 0 (arrays get 0/0 = NaN too)
            return PatchPartials(g, math.nan, zero, math.nan, zero, zero)
        return PatchPartials(g, scaled_d1 / a, zero, scaled_d2 / (a * a), zero, zero)
