"""The LuGre parameter record and the Stribeck curve every LuGre model shares (docs/model.md §3).

g(s) = μ_c + (μ_s − μ_c)·exp(−|s/v_s|^α)        (thesis (3.11))
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from tirebench_params.ranges import Range, check_fields, non_negative, positive, raise_if

from ..ops import ARRAY, Ops, Value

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
