"""What the bench's sensors report for a true state: quantisation, noise, range.

Used by the device simulator to turn the bench model's state into the raw
readings a real microcontroller would send:

- :class:`EncoderModel`: an incremental (quadrature) encoder.  The count is
  c = ⌊(θ + n)·N/(2π)⌋ mod 2³², θ the shaft angle [rad], N the counts per
  revolution after quadrature decoding, n an optional angle noise [rad RMS]
  (edge jitter, disc eccentricity, …).
- :class:`AnalogSensorModel`: a sensor behind an ADC.  The raw code is the
  calibration's inverse of (value + noise), rounded and clipped to the ADC
  range: raw = clip(round(offset + (x + n)/gain), raw_min, raw_max).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .calibration import LinearCalibration
from .counters import UINT32_MODULUS


@dataclass(frozen=True)
class EncoderModel:
    """An incremental encoder.

    Attributes:
        counts_per_revolution: N, after quadrature decoding (4 × lines).
        angle_noise: n, angle noise [rad RMS] added before quantisation.
    """

    counts_per_revolution: int = 4096
    angle_noise: float = 0.0

    def __post_init__(self) -> None:
        n = self.counts_per_revolution
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= 1 << 31:
            raise ValueError(
                f"encoder counts_per_revolution must be an integer in [1, 2^31], got {n!r}"
            )
        if not (math.isfinite(self.angle_noise) and self.angle_noise >= 0.0):
            raise ValueError(
                f"encoder angle_noise must be a finite number >= 0 rad, got {self.angle_noise!r}"
            )

    def count(self, angle: float, rng: np.random.Generator) -> int:
        """The raw (mod 2³²) count at shaft angle θ [rad]."""
        noisy = angle + (rng.normal(0.0, self.angle_noise) if self.angle_noise else 0.0)
        return math.floor(noisy * self.counts_per_revolution / (2.0 * math.pi)) % UINT32_MODULUS


@dataclass(frozen=True)
class AnalogSensorModel:
    """A linear sensor behind an ADC.

    Attributes:
        calibration: the sensor's true calibration (value = gain·(raw − offset)).
        noise: additive noise on the value [SI units, RMS].
        raw_min, raw_max: the ADC's code range (inclusive).
    """

    calibration: LinearCalibration
    noise: float = 0.0
    raw_min: int = 0
    raw_max: int = 4095

    def __post_init__(self) -> None:
        if not (math.isfinite(self.noise) and self.noise >= 0.0):
            raise ValueError(f"sensor noise must be a finite number >= 0, got {self.noise!r}")
        if not self.raw_min < self.raw_max:
            raise ValueError(f"sensor raw range [{self.raw_min}, {self.raw_max}] is empty")

    def raw(self, value: float, rng: np.random.Generator) -> int:
        noisy = value + (rng.normal(0.0, self.noise) if self.noise else 0.0)
        code = float(self.calibration.to_raw(noisy))
        if not math.isfinite(code):
            return self.raw_max
        return int(min(max(round(code), self.raw_min), self.raw_max))

    @property
    def value_range(self) -> tuple[float, float]:
        """The values the ADC can represent (ordered)."""
        ends = sorted(
            (
                float(self.calibration.to_value(self.raw_min)),
                float(self.calibration.to_value(self.raw_max)),
            )
        )
        return ends[0], ends[1]


def default_current_sensor(noise: float = 0.005) -> AnalogSensorModel:
    """A ±5 A Hall sensor on a 12-bit ADC: 2.44 mA/count, zero at mid-scale."""
    return AnalogSensorModel(
        LinearCalibration(gain=10.0 / 4096.0, offset=2048.0, unit="A"), noise, 0, 4095
    )


def default_load_cell(noise: float = 0.1) -> AnalogSensorModel:
    """A load cell on a 24-bit ADC: 0.001 N/count, ±8.4 kN span."""
    return AnalogSensorModel(
        LinearCalibration(gain=1e-3, offset=0.0, unit="N"), noise, -(1 << 23), (1 << 23) - 1
    )


def default_torque_sensor(noise: float = 0.002) -> AnalogSensorModel:
    """A shaft torque sensor on a 24-bit ADC: 1e-5 N·m/count, ±84 N·m span."""
    return AnalogSensorModel(
        LinearCalibration(gain=1e-5, offset=0.0, unit="N·m"), noise, -(1 << 23), (1 << 23) - 1
    )
