"""A constant profile x(t) = x₀ (docs/model.md §4: the thesis's 8 m/s cruise)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .base import ProfileDerivatives, SmoothProfile, as_time_array


class ConstantProfile(SmoothProfile):
    """x(t) = value for all t; every derivative is zero."""

    kind = "constant"

    def __init__(self, value: float) -> None:
        if not math.isfinite(value):
            raise ValueError(f"constant profile: value must be finite, got {value!r}")
        self.value = float(value)

    def evaluate(self, time: ArrayLike) -> ProfileDerivatives:
        t = as_time_array(time)
        zero = np.zeros_like(t)
        return ProfileDerivatives(np.full_like(t, self.value), zero, zero.copy(), zero.copy())

    def describe(self) -> str:
        return f"constant {self.value:g}"
