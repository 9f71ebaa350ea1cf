"""The contact patch of the distributed LuGre model: load distribution and its transform.

docs/model.md §3 item 3.  The bristles along the patch ζ ∈ [0, L_c] carry the
normalised normal-load density w(ζ) (∫ w dζ = 1): uniform, w = 1/L_c, or
trapezoidal (linear ramps of length ρ·L_c at both ends, flat in between).

At steady state every bristle obeys R1|ω1|·dz/dζ = s − σ0|s|z/g(s) with
z(0) = 0, so z(ζ) = (s·g/(σ0|s|))·(1 − exp(−ζ/Z)) with the relaxation length
Z = R1|ω1|·g(s)/(σ0|s|) [m], and

    μ_ss = sgn(s)·g(s)·(1 − E) + σ2·s,   E = ∫ exp(−ζ/Z)·w(ζ) dζ.

E is the Laplace transform of w at p = 1/Z.  A trapezoid is the convolution
of two boxes (lengths ρL and (1−ρ)L), so with ψ(y) = (1 − e^{−y})/y

    E = ψ(ρ·x)·ψ((1 − ρ)·x),   x = L_c/Z   (uniform: ρ = 0, E = ψ(x)),

which for the uniform load gives the closed form of docs/model.md §3:
1 − E = 1 − (Z/L_c)(1 − exp(−L_c/Z)).

This module evaluates E and its derivatives in the two forms the steady-state
map needs without cancellation: as a power series in x for x < 1 (small slip,
long relaxation length) and in Z for x ≥ 1 (down to Z = 0, the locked wheel).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .ops import ARRAY, Ops, Value

FloatArray = NDArray[np.float64]

#: Series terms: 1/(k+1)! < 1e-17 beyond this, for arguments below 1.
_SERIES_TERMS = 20
#: Arguments above this are exp-underflow safe: y·e^{−y} is taken as 0.
_EXP_UNDERFLOW = 700.0


def _psi_coefficients(scale: float) -> FloatArray:
    """Taylor coefficients of ψ(scale·x) in x, lowest order first."""
    k = np.arange(_SERIES_TERMS)
    return np.array([(-scale) ** int(n) / math.factorial(int(n) + 1) for n in k])


def _poly(coefficients: Iterable[float]) -> tuple[float, ...]:
    """Highest order first, as plain floats (for numpy's polyval and the float Horner)."""
    return tuple(float(c) for c in coefficients)


_PSI_SERIES = _poly(_psi_coefficients(1.0)[::-1])
_PSI_SERIES_D1 = _poly(np.polyder(_PSI_SERIES))
_PSI_SERIES_D2 = _poly(np.polyder(_PSI_SERIES, 2))


def psi(y: Value, ops: Ops = ARRAY) -> tuple[Value, Value, Value]:
    """ψ(y) = (1 − e^{−y})/y and its first two derivatives, for 0 ≤ y ≤ ∞.

    Series below y = 1 (the closed forms cancel there), closed forms above;
    ψ(∞) = ψ'(∞) = ψ''(∞) = 0.
    """
    small = y < 1.0
    ys = ops.where(small, y, 0.0)
    yl = ops.where(small, 1.0, y)
    e = ops.exp(-yl)
    value_l = -ops.expm1(-yl) / yl
    d1_l = (e - value_l) / yl
    d2_l = (-e - 2.0 * d1_l) / yl
    return (
        ops.where(small, ops.poly(_PSI_SERIES, ys), value_l),
        ops.where(small, ops.poly(_PSI_SERIES_D1, ys), d1_l),
        ops.where(small, ops.poly(_PSI_SERIES_D2, ys), d2_l),
    )


@dataclass(frozen=True)
class PatchCells:
    """The cells of the reference discretisation of a patch (docs/model.md §3 item 3).

    Nodal first-order upwind: the deflections z_j at ζ_j = j·Δζ, j = 1…N (z_0 = 0 at
    the leading edge), and the trapezoid rule for the patch integral.

    Attributes:
        count: N, number of cells [-].
        length: Δζ = L_c/N, cell length [m]; a state moves through a cell at the
            rate R1|ω1|/Δζ [1/s].
        weights: W_j, the nodes' weights in the patch integral (:meth:`ContactPatch.nodal_weights`).
    """

    count: int
    length: float
    weights: FloatArray


class ContactPatch:
    """Patch geometry and load distribution (docs/model.md §3 item 3).

    Args:
        length: L_c, patch length [m].
        distribution: ``"uniform"`` or ``"trapezoidal"``.
        ramp_fraction: ρ, each ramp's length as a fraction of L_c (trapezoidal only).
    """

    def __init__(
        self, length: float, distribution: str = "uniform", ramp_fraction: float = 0.25
    ) -> None:
        if not length > 0.0:
            raise ValueError(f"patch length must be > 0 m, got {length!r}")
        if distribution == "uniform":
            ramp = 0.0
        elif distribution == "trapezoidal":
            if not 0.0 < ramp_fraction <= 0.5:
                raise ValueError(
                    f"trapezoid ramp fraction must be in (0, 0.5], got {ramp_fraction!r}"
                )
            ramp = float(ramp_fraction)
        else:
            raise ValueError(
                f"load distribution must be 'uniform' or 'trapezoidal', got {distribution!r}"
            )
        self.length = float(length)
        self.distribution = distribution
        self.ramp_fraction = ramp
        # E(x) = ψ(ρx)ψ((1−ρ)x) as a series; φ2(x)/x² = (1 − E − x/2)/x² is then
        # the series −Σ_{k≥2} e_k x^(k−2), free of the cancellation in 1 − E − x/2.
        product = np.convolve(_psi_coefficients(ramp), _psi_coefficients(1.0 - ramp))[
            :_SERIES_TERMS
        ]
        remainder = (-product[2:])[::-1]
        self._remainder_series = _poly(remainder)
        self._remainder_series_d1 = _poly(np.polyder(remainder))
        self._remainder_series_d2 = _poly(np.polyder(remainder, 2))

    def load_density(self, position: FloatArray) -> FloatArray:
        """w(ζ) [1/m], zero outside the patch, ∫ w dζ = 1."""
        zeta = np.asarray(position, dtype=float)
        inside = (zeta >= 0.0) & (zeta <= self.length)
        if self.ramp_fraction == 0.0:
            return np.where(inside, 1.0 / self.length, 0.0)
        ramp = self.ramp_fraction * self.length
        height = 1.0 / (self.length - ramp)
        shape = np.minimum(1.0, np.minimum(zeta, self.length - zeta) / ramp)
        return np.where(inside, height * np.clip(shape, 0.0, 1.0), 0.0)

    def nodal_weights(self, cell_count: int) -> FloatArray:
        """Trapezoid-rule weights W_j of the nodes ζ_j = j·L_c/N, j = 1…N.

        Node 0 (the leading edge, z = 0) carries weight W_0 but no deflection,
        so it is omitted; the weights are normalised so that Σ_{j=0..N} W_j = 1
        exactly (a fully slid patch then gives μ = sgn(s)·g(s) + σ2·s).
        """
        if cell_count < 1:
            raise ValueError(f"cell count must be ≥ 1, got {cell_count!r}")
        nodes = np.linspace(0.0, self.length, cell_count + 1)
        weights = self.load_density(nodes) * (self.length / cell_count)
        weights[0] *= 0.5
        weights[-1] *= 0.5
        normalised: FloatArray = weights[1:] / weights.sum()
        return normalised

    def remainder_series(self, x: Value, ops: Ops = ARRAY) -> tuple[Value, Value, Value]:
        """p(x) = (1 − E(x) − x/2)/x² and p', p'' for 0 ≤ x ≤ 1 (power series).

        With φ(x) = 1 − E(x): φ = x/2 + x²·p(x); the linear part is the
        map's slope σ0·L_c/2 at s = 0 (symmetric load: mean position L_c/2).
        """
        return (
            ops.poly(self._remainder_series, x),
            ops.poly(self._remainder_series_d1, x),
            ops.poly(self._remainder_series_d2, x),
        )

    def transform_in_length(
        self, relaxation_length: Value, ops: Ops = ARRAY
    ) -> tuple[Value, Value, Value]:
        """E(Z) and dE/dZ [1/m], d²E/dZ² [1/m²] for Z ≤ L_c (x ≥ 1), including Z = 0."""
        z = relaxation_length
        value, d1, d2 = self._box_factor((1.0 - self.ramp_fraction) * self.length, z, ops)
        if self.ramp_fraction == 0.0:
            return value, d1, d2
        v1, a1, b1 = self._box_factor(self.ramp_fraction * self.length, z, ops)
        return v1 * value, a1 * value + v1 * d1, b1 * value + 2.0 * a1 * d1 + v1 * d2

    @staticmethod
    def _box_factor(box: float, relaxation_length: Value, ops: Ops) -> tuple[Value, Value, Value]:
        """ψ(c/Z) and its Z-derivatives for a box of length c (c > 0)."""
        z = relaxation_length
        positive = z > 0.0
        y = ops.where(positive, box / ops.where(positive, z, 1.0), math.inf)
        value, d1_y, d2_y = psi(y, ops)
        short = y >= 1.0
        # For y ≥ 1 (short relaxation length, down to Z = 0) closed forms in y:
        # dψ/dZ = (1 − e^{−y} − y e^{−y})/c, d²ψ/dZ² = −y³e^{−y}/c².
        ys = ops.where(short, ops.minimum(y, _EXP_UNDERFLOW), 1.0)
        e = ops.exp(-ys)
        d1_short = (-ops.expm1(-ys) - ys * e) / box
        d2_short = -(ys**3) * e / box**2
        # For y < 1 the chain rule through ψ(y) is exact and Z = c/y is finite.
        zl = ops.where(short, 1.0, z)
        yl = ops.where(short, 1.0, y)
        d1_long = -d1_y * yl / zl
        d2_long = (yl * yl * d2_y + 2.0 * yl * d1_y) / (zl * zl)
        return value, ops.where(short, d1_short, d1_long), ops.where(short, d2_short, d2_long)
