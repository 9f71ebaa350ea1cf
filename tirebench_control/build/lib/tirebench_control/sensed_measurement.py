"""The device simulator's sensors between the plant and the controller, offline.

For robustness studies of the closed loop (docs/observer.md): each true
measurement (ω1, ω2, i) of :func:`tirebench_control.closed_loop.run_closed_loop`
is turned into what the hardware path would deliver — the shaft angles
(integrated from the speeds with the trapezoid rule) read by the encoder
models of the device simulator (:class:`~tirebench_model.sensor_models.EncoderModel`,
quantisation and angle noise), speeds from the driver's velocity estimator
(:func:`~tirebench_model.velocity_estimator.make_velocity_estimator`,
Kalman, 150 rad/s by default), and the current read by the current sensor's
ADC model (noise, 12-bit quantisation).  Same sensor models, seeded, so a run
is reproducible.

:class:`SensedController` wraps a controller: it has the same ``compute`` /
``reset`` interface, so the closed loop needs no change, and the errors the
controller reports are those it sees; the true errors are in the plant's series.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tirebench_control.controller import Controller
from tirebench_control.gains import GainsRecord
from tirebench_control.signals import ControlOutput, Measurement, ReferencePoint
from tirebench_model.friction.base import FrictionModel
from tirebench_model.sensor_models import (
    AnalogSensorModel,
    EncoderModel,
    default_current_sensor,
)
from tirebench_model.velocity_estimator import make_velocity_estimator


@dataclass(frozen=True)
class SensorSuite:
    """The sensors of the device simulator's defaults (``tirebench device-sim``).

    Attributes:
        tire_encoder, roller_encoder: encoder models (4096 counts/rev).
        current_sensor: ±5 A Hall sensor on a 12-bit ADC, 5 mA RMS noise.
        velocity_estimator: ``kalman`` or ``difference`` (the driver's choice).
        velocity_bandwidth: ω_b of the Kalman estimator [rad/s].
        seed: seed of the sensor noise.
    """

    tire_encoder: EncoderModel = field(default_factory=EncoderModel)
    roller_encoder: EncoderModel = field(default_factory=EncoderModel)
    current_sensor: AnalogSensorModel = field(default_factory=default_current_sensor)
    velocity_estimator: str = "kalman"
    velocity_bandwidth: float = 150.0
    seed: int = 0


class SensedController:
    """A controller that sees the bench through :class:`SensorSuite` (module docstring).

    It stands in for the wrapped law: its kind, gains, limit and map are the law's.
    """

    #: The wrapped law checks its own period; the loop's period is the sensors' sampling.
    control_period = None

    def __init__(self, controller: Controller, sensors: SensorSuite, control_period: float) -> None:
        self.controller = controller
        self.sensors = sensors
        self._period = float(control_period)
        self.kind = controller.kind
        self.voltage_limit = controller.voltage_limit
        self.reset()

    @property
    def gains(self) -> GainsRecord:
        return self.controller.gains

    @property
    def friction_map(self) -> FrictionModel | None:
        return self.controller.friction_map

    def describe(self) -> str:
        return self.controller.describe()

    def take_over(self, running: Controller) -> None:
        """The wrapped law takes over the running one's state (the sensors start afresh only
        at :meth:`reset`)."""
        inner = running.controller if isinstance(running, SensedController) else running
        self.controller.take_over(inner)

    def reset(self, start_mode: str = "steady") -> None:
        self.controller.reset(start_mode)
        self._rng = np.random.default_rng(self.sensors.seed)
        self._angles: list[float] | None = None
        self._last: Measurement | None = None
        self._estimators = [
            make_velocity_estimator(
                self.sensors.velocity_estimator,
                encoder.counts_per_revolution,
                self._period,
                bandwidth=self.sensors.velocity_bandwidth,
                angle_noise=encoder.angle_noise,
            )
            for encoder in (self.sensors.tire_encoder, self.sensors.roller_encoder)
        ]

    def sense(self, true: Measurement) -> Measurement:
        """What the controller reads for the true state ``true``."""
        speeds = (true.tire_speed, true.roller_speed)
        if self._angles is None:
            self._angles = [float(self._rng.uniform(0.0, 2.0 * math.pi)) for _ in speeds]
        else:
            assert self._last is not None
            dt = true.time - self._last.time
            last = (self._last.tire_speed, self._last.roller_speed)
            self._angles = [
                a + 0.5 * dt * (w0 + w) for a, w0, w in zip(self._angles, last, speeds, strict=True)
            ]
        self._last = true
        measured = []
        for angle, speed, encoder, estimator in zip(
            self._angles,
            speeds,
            (self.sensors.tire_encoder, self.sensors.roller_encoder),
            self._estimators,
            strict=True,
        ):
            count = encoder.count(angle, self._rng)
            if not estimator.initialised:
                estimator.reset(
                    count, speed
                )  # as if the filter had tracked the steady start before the run
                measured.append(speed)
            else:
                measured.append(estimator.update(count))
        sensor = self.sensors.current_sensor
        current = float(sensor.calibration.to_value(sensor.raw(true.current, self._rng)))
        return Measurement(measured[0], measured[1], current, true.time)

    def compute(self, measurement: Measurement, reference: ReferencePoint) -> ControlOutput:
        return self.controller.compute(self.sense(measurement), reference)
