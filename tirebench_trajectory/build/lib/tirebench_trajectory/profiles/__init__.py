"""Smooth time profiles (C³ or better, analytic derivatives to third order).

MODEL.md §4: constant, ramp with degree-7 smoothstep corners, positive
sinusoid, and a quintic smoothing spline through CSV samples.
"""

from __future__ import annotations

from .base import ProfileDerivatives, SmoothProfile
from .constant import ConstantProfile
from .corner_blended import DEFAULT_BLEND_TIME, CornerBlendedProfile, ramp_profile
from .sampled import SampleFileError, SmoothingSplineProfile, read_samples_csv
from .sinusoid import SinusoidProfile

__all__ = [
    "DEFAULT_BLEND_TIME",
    "ConstantProfile",
    "CornerBlendedProfile",
    "ProfileDerivatives",
    "SampleFileError",
    "SinusoidProfile",
    "SmoothProfile",
    "SmoothingSplineProfile",
    "ramp_profile",
    "read_samples_csv",
]
