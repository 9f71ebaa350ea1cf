"""Smooth time profiles (C³ or better, analytic derivatives to third order).

docs/model.md §4: constant, ramp with degree-7 smoothstep corners, positive
sinusoid, and CSV samples: by default their shape-preserving C³ interpolant, on
request a quintic smoothing spline.
"""

from __future__ import annotations

from .base import ProfileDerivatives, SmoothProfile
from .constant import ConstantProfile
from .corner_blended import DEFAULT_BLEND_TIME, CornerBlendedProfile, ramp_profile
from .sampled import (
    DEFAULT_POINT_TOLERANCE,
    FITS,
    SampledHermiteProfile,
    SampledProfileWarning,
    SampleFileError,
    SmoothingSplineProfile,
    read_samples_csv,
)
from .sinusoid import SinusoidProfile

__all__ = [
    "DEFAULT_BLEND_TIME",
    "DEFAULT_POINT_TOLERANCE",
    "FITS",
    "SampledHermiteProfile",
    "SampledProfileWarning",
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
