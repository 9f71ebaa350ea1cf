"""Derived contact kinematics of the bench, docs/model.md §1.

    v = R2·ω2                                   roller surface ("vehicle") speed (2.5)
    s = R2·ω2 − R1·ω1                           slip velocity (2.9); s < 0 in traction
    λ = s / max(R2|ω2|, R1|ω1|, v_eps)          signed slip ratio, v_eps = 0.01 m/s

|λ| equals the thesis's braking (3.3) and traction (3.4) definitions.

Every module that needs s (or its rate ṡ = R2·ω̇2 − R1·ω̇1) calls
:func:`slip_velocity`, so a change of the bench's kinematics is made here.
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
#: A speed as the callers hold it: a float (plant, controllers: per sample) or an array
#: (analysis, metrics: per run); the slip comes back the same kind.
Speed = TypeVar("Speed", float, FloatArray)

#: v_eps [m/s]: floor of the slip-ratio denominator (docs/model.md §1).
SLIP_RATIO_SPEED_FLOOR = 0.01


def slip_velocity(
    tire_speed: Speed, roller_speed: Speed, tire_radius: float, roller_radius: float
) -> Speed:
    """s = R2·ω2 − R1·ω1 [m/s] from ω1, ω2 [rad/s] (docs/model.md §1, thesis (2.9)).

    Floats stay floats (no numpy on the per-sample paths), arrays stay arrays.
    Linear in the speeds, so the same call turns ω̇1, ω̇2 [rad/s²] into ṡ [m/s²].
    """
    return roller_radius * roller_speed - tire_radius * tire_speed


def slip_ratio(
    tire_speed: ArrayLike, roller_speed: ArrayLike, tire_radius: float, roller_radius: float
) -> FloatArray:
    """Signed slip ratio λ [-] from ω1, ω2 [rad/s] (docs/model.md §1)."""
    tire_surface = tire_radius * np.asarray(tire_speed, dtype=float)
    roller_surface = roller_radius * np.asarray(roller_speed, dtype=float)
    scale = np.maximum(
        np.maximum(np.abs(roller_surface), np.abs(tire_surface)), SLIP_RATIO_SPEED_FLOOR
    )
    return (roller_surface - tire_surface) / scale


def slip_ratio_of_floats(
    tire_speed: float, roller_speed: float, tire_radius: float, roller_radius: float
) -> float:
    """:func:`slip_ratio` for one sample, with the math of floats (the same operations, so the
    same bits; a NaN speed gives NaN as there): the plant publishes it every step."""
    tire_surface = tire_radius * tire_speed
    roller_surface = roller_radius * roller_speed
    scale = max(abs(roller_surface), abs(tire_surface), SLIP_RATIO_SPEED_FLOOR)
    return (roller_surface - tire_surface) / scale
