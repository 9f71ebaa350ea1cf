"""The roller's load torque T_load(ω2) and its derivatives, docs/model.md §2.

    T_load(ω2) = R2·C_ax·v·|v| + B2·ω2,   v = R2·ω2
               = C_ax·R2³·ω2·|ω2| + B2·ω2                               [N·m]

The quadratic ("aerodynamic") term stands for the vehicle's drag scaled to
the roller; the thesis's chapter 4 drops one factor R2 from it (**[fix]**,
docs/model.md §2).  An optional brake/disturbance torque is not part of T_load:
the bench dynamics add it (:mod:`tirebench_model.dynamics`).

Derivatives in ω2 (for the trajectory generator's μ_d and its rates, §4, and
the controller's ℓ(ω2) = T_load/I2, §5):

    T'   = 2·C_ax·R2³·|ω2| + B2
    T''  = 2·C_ax·R2³·sgn(ω2)        (jumps at ω2 = 0; the generator keeps v ≥ v_min > 0)
    T''' = 0                         (for ω2 ≠ 0)

:class:`RollerLoad` evaluates plain floats without numpy (a controller's
per-sample hot path) and arrays alike; :func:`roller_load_torque_derivatives`
is the array form with named fields.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike

from .friction.base import FloatArray
from .parameters import BenchParameters

#: ω2 and what is computed from it: a float for a float, an array for an array.
Speed = TypeVar("Speed", float, FloatArray)


@dataclass(frozen=True)
class RollerLoad:
    """T_load(ω2) of one bench.

    Attributes:
        roller_radius: R2 [m].
        load_coefficient: C_ax [N·s²/m²].
        roller_viscous_friction: B2 [N·m·s/rad].
    """

    roller_radius: float
    load_coefficient: float
    roller_viscous_friction: float
    _quadratic: float = field(init=False, repr=False, compare=False)  # C_ax·R2³, set below

    def __post_init__(self) -> None:
        object.__setattr__(self, "_quadratic", self.load_coefficient * self.roller_radius**3)

    @classmethod
    def from_parameters(cls, params: BenchParameters) -> RollerLoad:
        return cls(params.roller_radius, params.load_coefficient, params.roller_viscous_friction)

    @property
    def quadratic_coefficient(self) -> float:
        """C_ax·R2³ [N·m·s²/rad²]."""
        return self._quadratic

    def torque(self, roller_speed: Speed) -> Speed:
        """T_load [N·m] for ω2 [rad/s] (float in, float out; array in, array out)."""
        return (
            self._quadratic * roller_speed * abs(roller_speed)
            + self.roller_viscous_friction * roller_speed
        )

    def scalar_torque_derivatives(self, roller_speed: float) -> tuple[float, float, float]:
        """(T, T', T'') for one ω2 [rad/s] in plain floats: the controller's per-period path,
        where the order check and tuple slicing of :meth:`torque_derivatives` would dominate."""
        quadratic = self._quadratic
        magnitude = abs(roller_speed)
        viscous = self.roller_viscous_friction
        sign = 1.0 if roller_speed > 0.0 else (-1.0 if roller_speed < 0.0 else 0.0)
        return (
            quadratic * roller_speed * magnitude + viscous * roller_speed,
            2.0 * quadratic * magnitude + viscous,
            2.0 * quadratic * sign,
        )

    def torque_derivatives(self, roller_speed: Speed, order: int = 3) -> tuple[Speed, ...]:
        """(T, T', …) up to the ``order``-th derivative in ω2 (order 0…3)."""
        if order not in (0, 1, 2, 3):
            raise ValueError(f"derivative order must be 0, 1, 2 or 3, got {order!r}")
        quadratic = self._quadratic
        w2 = roller_speed
        if isinstance(w2, np.ndarray):
            sign = np.sign(w2)
        else:
            sign = (w2 > 0.0) - (w2 < 0.0)
        values = (
            quadratic * w2 * abs(w2) + self.roller_viscous_friction * w2,
            2.0 * quadratic * abs(w2) + self.roller_viscous_friction,
            2.0 * quadratic * sign,
            0.0 * w2,
        )
        return values[: order + 1]


@dataclass(frozen=True)
class RollerLoadTorque:
    """T_load and its derivatives in ω2, each with the shape of the input.

    Attributes:
        torque: T_load [N·m].
        d_roller_speed: dT/dω2 [N·m·s/rad].
        d2_roller_speed: d²T/dω2² [N·m·s²/rad²].
        d3_roller_speed: d³T/dω2³ [N·m·s³/rad³].
    """

    torque: FloatArray
    d_roller_speed: FloatArray
    d2_roller_speed: FloatArray
    d3_roller_speed: FloatArray


def roller_load_torque(params: BenchParameters, roller_speed: ArrayLike) -> FloatArray:
    """T_load(ω2) [N·m] for ω2 [rad/s] (docs/model.md §2)."""
    torque: FloatArray = RollerLoad.from_parameters(params).torque(
        np.asarray(roller_speed, dtype=float)
    )
    return torque


def roller_load_torque_derivatives(
    params: BenchParameters, roller_speed: ArrayLike
) -> RollerLoadTorque:
    """T_load(ω2) and its first three derivatives in ω2, as arrays."""
    load = RollerLoad.from_parameters(params)
    values = load.torque_derivatives(np.asarray(roller_speed, dtype=float), 3)
    return RollerLoadTorque(*(np.asarray(value, dtype=float) for value in values))
