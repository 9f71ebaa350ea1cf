"""A sinusoid x(t) = mean + amplitude·sin(2π·frequency·t + phase) (docs/model.md §4).

Used for the thesis's positive-sinusoid maneuver v_d = 6 + 2·sin(2π·0.2·t)
m/s; the speed maneuver additionally requires amplitude < mean (the speed
never reaches zero, thesis footnote 1) and mean − amplitude ≥ v_min.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .base import ProfileDerivatives, SmoothProfile, as_time_array


class SinusoidProfile(SmoothProfile):
    """mean + amplitude·sin(ωt + φ), ω = 2π·frequency; analytic derivatives."""

    kind = "sinusoid"

    def __init__(self, mean: float, amplitude: float, frequency: float, phase: float = 0.0) -> None:
        for label, value in (
            ("mean", mean),
            ("amplitude", amplitude),
            ("frequency", frequency),
            ("phase", phase),
        ):
            if not math.isfinite(value):
                raise ValueError(f"sinusoid profile: {label} must be finite, got {value!r}")
        if amplitude < 0.0:
            raise ValueError(f"sinusoid profile: amplitude must be ≥ 0, got {amplitude!r}")
        if frequency <= 0.0:
            raise ValueError(f"sinusoid profile: frequency must be > 0 Hz, got {frequency!r}")
        self.mean = float(mean)
        self.amplitude = float(amplitude)
        self.frequency = float(frequency)
        self.phase = float(phase)

    def evaluate(self, time: ArrayLike) -> ProfileDerivatives:
        t = as_time_array(time)
        omega = 2.0 * math.pi * self.frequency
        angle = omega * t + self.phase
        sine, cosine = np.sin(angle), np.cos(angle)
        a = self.amplitude
        return ProfileDerivatives(
            value=self.mean + a * sine,
            first=a * omega * cosine,
            second=-a * omega**2 * sine,
            third=-a * omega**3 * cosine,
        )

    def minimum(self) -> float:
        """Smallest value the profile takes: mean − amplitude."""
        return self.mean - self.amplitude

    def describe(self) -> str:
        phase = f" + {self.phase:g} rad" if self.phase else ""
        return f"sinusoid {self.mean:g} + {self.amplitude:g}·sin(2π·{self.frequency:g} Hz·t{phase})"
