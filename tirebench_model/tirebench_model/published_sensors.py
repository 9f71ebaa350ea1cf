"""What the simulated plant node publishes of its exact state: the bench's sensors, optionally.

By default the simulated plant publishes its physics state exactly.  A
parameter set may give it sensors (``sensor_*`` keys, all off by default, so
existing sets and results are unchanged); the plant node then publishes, in
each ``PlantState``, what the hardware driver would read of the same state
(docs/hardware_protocol.md §7), using the device simulator's own models
(:mod:`tirebench_model.sensor_models`) and the driver's speed
estimator (:mod:`tirebench_model.velocity_estimator`):

- ``sensor_encoder_counts`` N > 0: each shaft's angle θ (the trapezoid
  integral of its exact speed, from a random phase) is counted by an
  incremental encoder of N counts/rev and ω is the driver's steady-state
  Kalman estimate (ω_b = 150 rad/s); v, s, λ follow from the estimated speeds
  (``plant_report.plant_state_message``).  0: exact speeds.
- ``sensor_current_noise`` [A RMS] and ``sensor_current_bias`` [A]: the
  armature current i + bias + white noise through the ±5 A Hall sensor's
  12-bit ADC (2.44 mA/count) and back; both 0: exact current (no ADC).
- ``sensor_friction_noise`` [-, RMS]: white noise on the published μ (a
  torque-sensor measurement; ``friction_source`` stays *simulated*).
- ``sensor_seed``: the noise generator's seed.  The generator restarts from
  it at every reset, so the same maneuver twice gives identical samples.

Only what is published changes: the physics (``simulator.state``), the
safety supervisor's trips and the integration never see the noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .parameters import BenchParameters
from .sensor_models import AnalogSensorModel, EncoderModel, default_current_sensor
from .velocity_estimator import VelocityEstimator, make_velocity_estimator

#: ω_b of the Kalman speed estimator [rad/s]: the hardware driver's default.
SPEED_ESTIMATOR_BANDWIDTH = 150.0


@dataclass(frozen=True)
class SensorNoise:
    """The sensors of a parameter set (module docstring; all zero: exact publication).

    Attributes:
        encoder_counts: N, counts per revolution of both encoders (0: exact speeds).
        current_noise: σ_i, white noise on the current [A RMS].
        current_bias: b_i, constant offset of the current sensor [A].
        friction_noise: σ_μ, white noise on μ [-].
        seed: of the noise generator.
    """

    encoder_counts: int = 0
    current_noise: float = 0.0
    current_bias: float = 0.0
    friction_noise: float = 0.0
    seed: int = 0

    @classmethod
    def from_parameters(cls, params: BenchParameters) -> SensorNoise:
        return cls(
            encoder_counts=int(params.sensor_encoder_counts),
            current_noise=float(params.sensor_current_noise),
            current_bias=float(params.sensor_current_bias),
            friction_noise=float(params.sensor_friction_noise),
            seed=int(params.sensor_seed),
        )

    @property
    def enabled(self) -> bool:
        return bool(
            self.encoder_counts or self.current_noise or self.current_bias or self.friction_noise
        )


@dataclass(frozen=True)
class Measurement:
    """One published sample: ω1, ω2 [rad/s], i [A], μ [-]."""

    tire_speed: float
    roller_speed: float
    current: float
    friction_coefficient: float


class _EncoderChannel:
    """One shaft: exact speed → angle → encoder count → the driver's speed estimate."""

    def __init__(self, counts: int, period: float) -> None:
        self.encoder = EncoderModel(counts)
        self.counts = counts
        self.period = period
        self.angle = 0.0
        self.previous_speed = 0.0
        self.estimator: VelocityEstimator | None = None

    def reset(self, speed: float, rng: np.random.Generator) -> None:
        self.angle = float(rng.uniform(0.0, 2.0 * math.pi))
        self.previous_speed = speed
        self.estimator = make_velocity_estimator(
            "kalman", self.counts, self.period, bandwidth=SPEED_ESTIMATOR_BANDWIDTH
        )
        self.estimator.reset(self.encoder.count(self.angle, rng), speed)

    def measure(self, speed: float, rng: np.random.Generator) -> float:
        assert self.estimator is not None, "reset before measure"
        self.angle += 0.5 * (speed + self.previous_speed) * self.period
        self.previous_speed = speed
        return float(self.estimator.update(self.encoder.count(self.angle, rng)))


class PublishedSensors:
    """The sensor chain between the plant's exact state and its ``PlantState`` (module docstring).

    Call :meth:`reset` when the plant is reset, then :meth:`measure` for each
    published sample, in order.
    """

    def __init__(self, noise: SensorNoise, period: float) -> None:
        self.noise = noise
        self.period = period
        self.rng = np.random.default_rng(noise.seed)
        self.current_sensor: AnalogSensorModel = default_current_sensor(noise.current_noise)
        self.encoders = (
            (
                _EncoderChannel(noise.encoder_counts, period),
                _EncoderChannel(noise.encoder_counts, period),
            )
            if noise.encoder_counts
            else None
        )
        self.fresh = True
        self.last: tuple[int, Measurement] | None = None

    def reset(self) -> None:
        """Restart the noise from the seed; the encoders restart at the next sample measured."""
        self.rng = np.random.default_rng(self.noise.seed)
        self.fresh = True
        self.last = None

    def measure(
        self, step: int, tire_speed: float, roller_speed: float, current: float, friction: float
    ) -> Measurement:
        """What the sensors read of the exact sample of plant step ``step``.

        The same step again (a republished sample) gives the same reading; the first
        sample after a reset starts the encoders' speed estimates at its exact speeds.
        """
        noise = self.noise
        if not noise.enabled:
            return Measurement(tire_speed, roller_speed, current, friction)
        if self.last is not None and self.last[0] == step:
            return self.last[1]
        if self.encoders is not None:
            if self.fresh:
                self.encoders[0].reset(tire_speed, self.rng)
                self.encoders[1].reset(roller_speed, self.rng)
            else:
                tire_speed = self.encoders[0].measure(tire_speed, self.rng)
                roller_speed = self.encoders[1].measure(roller_speed, self.rng)
        self.fresh = False
        if noise.current_noise or noise.current_bias:
            sensor = self.current_sensor
            code = sensor.raw(current + noise.current_bias, self.rng)
            current = float(sensor.calibration.to_value(code))
        if noise.friction_noise:
            friction = friction + float(self.rng.normal(0.0, noise.friction_noise))
        measurement = Measurement(tire_speed, roller_speed, current, friction)
        self.last = (step, measurement)
        return measurement
