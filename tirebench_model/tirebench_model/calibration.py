"""Sensor calibration: raw ADC codes ↔ SI values, and fitting a calibration.

Every analogue sensor of the bench (current sensor, load cell, torque
sensor) is linear over its range:

    value = gain · (raw − offset)

with ``offset`` the raw code at zero (counts) and ``gain`` the SI value of
one count (A/count, N/count, N·m/count).  The driver turns raw codes into SI
with it; the device simulator turns SI into raw codes with its inverse (and
its own, possibly different, "true" calibration).

Fitting:
- :func:`zero_offset`: the offset from raw readings taken at a known zero
  (motor stopped, bench at rest, no load).
- :func:`fit_linear_calibration`: gain and offset by least squares from raw
  readings against reference values (e.g. a calibrated shunt or weights),
  with the residual so a bad calibration shows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class LinearCalibration:
    """value = gain·(raw − offset).

    Attributes:
        gain: SI units per count (≠ 0; its sign follows the sensor's wiring).
        offset: raw code at value 0 [counts].
        unit: SI unit of the value, for messages.
    """

    gain: float
    offset: float
    unit: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gain) and self.gain != 0.0):
            raise ValueError(
                f"calibration gain must be a finite non-zero number of {self.unit or 'SI units'}"
                f" per count, got {self.gain!r}"
            )
        if not math.isfinite(self.offset):
            raise ValueError(
                f"calibration offset must be a finite number of counts, got {self.offset!r}"
            )

    def to_value(self, raw: ArrayLike) -> np.ndarray | float:
        """SI value of raw codes."""
        result = self.gain * (np.asarray(raw, dtype=float) - self.offset)
        return float(result) if np.ndim(result) == 0 else result

    def to_raw(self, value: ArrayLike) -> np.ndarray | float:
        """Raw code (not rounded) that reads as ``value``."""
        result = np.asarray(value, dtype=float) / self.gain + self.offset
        return float(result) if np.ndim(result) == 0 else result


@dataclass(frozen=True)
class CalibrationFit:
    """A fitted calibration with its quality.

    Attributes:
        calibration: the fit.
        residual_rms: RMS of value − fit over the points [SI unit].
        points: number of points used.
    """

    calibration: LinearCalibration
    residual_rms: float
    points: int


def zero_offset(raw_at_zero: ArrayLike) -> float:
    """Offset [counts]: the mean raw reading at zero (MODEL-independent; rounding left to the
    user)."""
    readings = np.asarray(raw_at_zero, dtype=float).ravel()
    if readings.size == 0:
        raise ValueError("zero_offset needs at least one raw reading taken at zero")
    if not np.all(np.isfinite(readings)):
        raise ValueError("zero_offset: the raw readings must be finite")
    return float(np.mean(readings))


def fit_linear_calibration(raw: ArrayLike, reference: ArrayLike, unit: str = "") -> CalibrationFit:
    """Least-squares gain and offset from raw readings against reference values.

    Fits value = a·raw + b (``numpy.polynomial.polynomial.polyfit``), then
    gain = a, offset = −b/a.

    Raises:
        ValueError: fewer than two distinct raw readings, mismatched lengths,
            non-finite input, or a zero slope.
    """
    x = np.asarray(raw, dtype=float).ravel()
    y = np.asarray(reference, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError(
            f"fit_linear_calibration: {x.size} raw readings but {y.size} reference values"
        )
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("fit_linear_calibration: readings and references must be finite")
    if np.unique(x).size < 2:
        raise ValueError("fit_linear_calibration needs readings at two or more distinct raw codes")
    intercept, slope = np.polynomial.polynomial.polyfit(x, y, 1)
    # A slope whose effect over the readings' span is rounding error is no slope.
    if abs(slope) * float(np.ptp(x)) <= 1e-12 * max(float(np.max(np.abs(y))), 1e-300):
        raise ValueError(
            "fit_linear_calibration: the references do not change with the raw code (zero gain)"
        )
    calibration = LinearCalibration(gain=float(slope), offset=float(-intercept / slope), unit=unit)
    residual = y - (slope * x + intercept)
    return CalibrationFit(calibration, float(np.sqrt(np.mean(residual**2))), int(x.size))
