"""What the real bench's sensors would have recorded of a simulated run.

The simulated plant publishes its exact state; the hardware driver publishes
what its sensors resolve (docs/hardware_protocol.md §7).  To test that a fit
survives real measurements, a simulated run is passed through the same
measurement chain the driver applies, using the driver's own models
(:mod:`tirebench_hardware`):

- **speeds**: each shaft's angle (the trapezoid integral of the sampled
  speed, from a random encoder phase) quantised by an incremental encoder
  (:class:`~tirebench_model.sensor_models.EncoderModel`, default
  4096 counts/rev) and turned into ω by the driver's velocity estimator
  (default: steady-state Kalman filter, ω_b = 150 rad/s); s, λ and v are
  then computed from the estimated speeds, as the driver does;
- **current**: the Hall sensor behind a 12-bit ADC (2.44 mA/count) with
  white noise (default 5 mA RMS);
- **μ**: ``estimated`` — the driver's roller estimate
  μ = −(I2·dω2/dt + T_load(ω2))/(F_n·R2) with dω2/dt from a slower Kalman
  filter (ω_b = 20 rad/s), causal, as published on hardware without a
  torque sensor; or ``measured`` — the true μ plus white noise of the given
  RMS (a torque-sensor measurement taken as unbiased and without lag); or
  ``simulated`` — the truth, unchanged.

The voltage is recorded as applied (the device reports what it applied).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from tirebench_model.kinematics import slip_ratio, slip_velocity
from tirebench_model.parameters import BenchParameters
from tirebench_model.roller_load import roller_load_torque
from tirebench_model.sensor_models import EncoderModel, default_current_sensor
from tirebench_model.velocity_estimator import VELOCITY_ESTIMATORS, make_velocity_estimator

from .run_data import RunRecord

FRICTION_MEASUREMENTS = ("estimated", "measured", "simulated")


@dataclass(frozen=True)
class SensorChain:
    """The bench's sensors and the driver's estimators (module docstring).

    Attributes:
        counts_per_revolution: N of both encoders, after quadrature decoding.
        velocity_estimator: ``kalman`` or ``difference`` (the driver's names).
        velocity_bandwidth: ω_b of the Kalman speed estimator [rad/s].
        difference_window: n of the difference estimator [periods].
        acceleration_bandwidth: ω_b of the filter for dω2/dt in the μ estimate [rad/s].
        current_noise: white noise on the current sensor [A RMS] (before the ADC).
        friction: ``estimated``, ``measured`` or ``simulated`` (module docstring).
        friction_noise: white noise on a ``measured`` μ [-].
        seed: of the noise generator (the encoders' phases and the sensor noise).
    """

    counts_per_revolution: int = 4096
    velocity_estimator: str = "kalman"
    velocity_bandwidth: float = 150.0
    difference_window: int = 8
    acceleration_bandwidth: float = 20.0
    current_noise: float = 0.005
    friction: str = "estimated"
    friction_noise: float = 0.002
    seed: int = 0

    def __post_init__(self) -> None:
        if self.velocity_estimator not in VELOCITY_ESTIMATORS:
            raise ValueError(
                f"velocity_estimator must be one of {VELOCITY_ESTIMATORS}, got "
                f"{self.velocity_estimator!r}"
            )
        if self.friction not in FRICTION_MEASUREMENTS:
            raise ValueError(
                f"friction must be one of {FRICTION_MEASUREMENTS}, got {self.friction!r}"
            )
        for name in ("current_noise", "friction_noise"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        EncoderModel(self.counts_per_revolution)  # validates the resolution

    def describe(self) -> str:
        estimator = (
            f"Kalman ω_b = {self.velocity_bandwidth:g} rad/s"
            if self.velocity_estimator == "kalman"
            else f"difference over {self.difference_window} periods"
        )
        friction = {
            "estimated": "estimated from the roller (dω2/dt filter ω_b = "
            f"{self.acceleration_bandwidth:g} rad/s)",
            "measured": f"measured with {self.friction_noise:g} RMS noise",
            "simulated": "the simulated truth",
        }[self.friction]
        return (
            f"encoders {self.counts_per_revolution} counts/rev, speeds by {estimator}; current ADC "
            f"2.44 mA/count with {self.current_noise * 1e3:g} mA noise; μ {friction}; seed "
            f"{self.seed}"
        )


def _encoder_speeds(
    speed: np.ndarray,
    time: np.ndarray,
    chain: SensorChain,
    rng: np.random.Generator,
    acceleration_bandwidth: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(estimated ω, estimated dω/dt of a slower filter if asked) from the true sampled ω."""
    period = float(np.median(np.diff(time)))
    increments = 0.5 * (speed[1:] + speed[:-1]) * np.diff(time)
    angle = rng.uniform(0.0, 2.0 * math.pi) + np.concatenate(([0.0], np.cumsum(increments)))
    encoder = EncoderModel(chain.counts_per_revolution)
    counts = [encoder.count(float(a), rng) for a in angle]
    fast = make_velocity_estimator(
        chain.velocity_estimator,
        chain.counts_per_revolution,
        period,
        bandwidth=chain.velocity_bandwidth,
        window=chain.difference_window,
    )
    fast.reset(counts[0], float(speed[0]))
    slow = None
    if acceleration_bandwidth is not None:
        slow = make_velocity_estimator(
            "kalman", chain.counts_per_revolution, period, bandwidth=acceleration_bandwidth
        )
        slow.reset(counts[0], float(speed[0]))
    estimate = np.empty_like(speed)
    acceleration = np.zeros_like(speed)
    estimate[0] = speed[0]
    for k in range(1, speed.size):
        estimate[k] = fast.update(counts[k])
        if slow is not None:
            slow.update(counts[k])
            acceleration[k] = slow.acceleration
    return estimate, acceleration


def _adc_current(current: np.ndarray, noise: float, rng: np.random.Generator) -> np.ndarray:
    """The current as the driver reads it: (i + noise) through the default sensor's ADC and back."""
    sensor = dataclasses.replace(default_current_sensor(), noise=noise)
    noisy = current + (rng.normal(0.0, noise, current.size) if noise else 0.0)
    codes = np.clip(
        np.round(np.asarray(sensor.calibration.to_raw(noisy), dtype=float)),
        sensor.raw_min,
        sensor.raw_max,
    )
    return np.asarray(sensor.calibration.to_value(codes), dtype=float)


def measure_run(
    truth: RunRecord, params: BenchParameters, chain: SensorChain | None = None
) -> RunRecord:
    """The run as the bench's sensors and driver would have recorded it (module docstring).

    Args:
        truth: a simulated run (exact states, ``friction_source`` simulated).
        params: the bench it ran on (geometry, roller model for the μ estimate).
        chain: the sensors (default :class:`SensorChain`).
    """
    chain = chain or SensorChain()
    rng = np.random.default_rng(chain.seed)
    needs_acceleration = chain.friction == "estimated"
    tire_speed, _ = _encoder_speeds(truth.tire_speed, truth.time, chain, rng)
    roller_speed, roller_acceleration = _encoder_speeds(
        truth.roller_speed,
        truth.time,
        chain,
        rng,
        chain.acceleration_bandwidth if needs_acceleration else None,
    )
    current = _adc_current(truth.current, chain.current_noise, rng)
    r1, r2 = params.tire_radius, params.roller_radius
    if chain.friction == "estimated":
        # friction_from_roller (the driver's formula), for all samples at once.
        friction = -(
            params.roller_inertia * roller_acceleration + roller_load_torque(params, roller_speed)
        ) / (truth.normal_load * params.roller_radius)
    elif chain.friction == "measured":
        friction = truth.friction_coefficient + rng.normal(
            0.0, chain.friction_noise, truth.friction_coefficient.size
        )
    else:
        friction = truth.friction_coefficient.copy()
    notes = dict(truth.notes)
    notes["sensors"] = chain.describe()
    return RunRecord(
        name=truth.name,
        time=truth.time.copy(),
        tire_speed=tire_speed,
        roller_speed=roller_speed,
        current=current,
        interval_voltage=truth.interval_voltage.copy(),
        slip_velocity=slip_velocity(tire_speed, roller_speed, r1, r2),
        slip_ratio=np.asarray(slip_ratio(tire_speed, roller_speed, r1, r2), dtype=float),
        friction_coefficient=friction,
        friction_source=chain.friction,
        normal_load=truth.normal_load.copy(),
        procedure=truth.procedure,
        parameters=truth.parameters,
        notes=notes,
        source=truth.source,
    )
