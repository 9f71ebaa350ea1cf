"""``lugre_distributed``: bristles transported along the contact patch, docs/model.md §3 item 3.

Patch function of the steady-state map (transport along the patch, the
**[fix]** of thesis (3.6)): G = g·(1 − E(L_c/Z)), Z = r·g/(σ0·a), with E the
load distribution's transform (:mod:`..contact_patch`).
"""

from __future__ import annotations

import math
from typing import cast

import numpy as np

from ..base import FloatArray, FrictionState, StateStiffness
from ..contact_patch import ContactPatch, PatchCells
from ..ops import Ops, Value
from .parameters import LuGreParameters, stribeck_curve
from .steady_map import LuGreModel, PatchPartials


class LuGreDistributed(LuGreModel):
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
    :mod:`..contact_patch`).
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
        self.cells = PatchCells(self.cell_count, self.cell_length, self.weights)
        self._upwind = np.empty(self.cell_count)
        self._k = self._sigma0 * lugre.patch_length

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

    def state_stiffness(self, slip_velocity: float, tire_speed: float) -> StateStiffness:
        """σ1 + σ2, the local relaxation σ0|s|/g(s) and the cell transit rate R1|ω1|/Δζ."""
        s = slip_velocity
        return StateStiffness(
            self._sigma1 + self._sigma2,
            self._sigma0 * abs(s) / self.stribeck(s),
            self.tire_radius * abs(tire_speed) / self.cell_length,
        )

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

    def _patch_partials(self, a: Value, r: Value, ops: Ops) -> PatchPartials:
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
        short_patch = PatchPartials(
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
        long_patch = PatchPartials(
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
        return PatchPartials._make(
            ops.where(short, x_short, x_long)
            for x_short, x_long in zip(short_patch, long_patch, strict=True)
        )
