"""Derived contact kinematics of the bench, MODEL.md §1.

    v = R2·ω2                                   roller surface ("vehicle") speed (2.5)
    s = R2·ω2 − R1·ω1                           slip velocity (2.9); s < 0 in traction
    λ = s / max(R2|ω2|, R1|ω1|, v_eps)          signed slip ratio, v_eps = 0.01 m/s

|λ| equals the thesis's braking (3.3) and traction (3.4) definitions.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: v_eps [m/s]: floor of the slip-ratio denominator (MODEL.md §1).
SLIP_RATIO_SPEED_FLOOR = 0.01


def slip_velocity(
    tire_speed: ArrayLike, roller_speed: ArrayLike, tire_radius: float, roller_radius: float
) -> FloatArray:
    """s = R2·ω2 − R1·ω1 [m/s] from ω1, ω2 [rad/s] (MODEL.md §1, thesis (2.9))."""
    return roller_radius * np.asarray(roller_speed, dtype=float) - tire_radius * np.asarray(
        tire_speed, dtype=float
    )


def slip_ratio(
    tire_speed: ArrayLike, roller_speed: ArrayLike, tire_radius: float, roller_radius: float
) -> FloatArray:
    """Signed slip ratio λ [-] from ω1, ω2 [rad/s] (MODEL.md §1)."""
    tire_surface = tire_radius * np.asarray(tire_speed, dtype=float)
    roller_surface = roller_radius * np.asarray(roller_speed, dtype=float)
    scale = np.maximum(
        np.maximum(np.abs(roller_surface), np.abs(tire_surface)), SLIP_RATIO_SPEED_FLOOR
    )
    return (roller_surface - tire_surface) / scale
