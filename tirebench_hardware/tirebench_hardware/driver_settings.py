"""The hardware driver's own settings (besides the bench set): timeouts, estimators, calibrations.

:class:`DriverSettings` is what the driver node reads from its ROS parameters
(:mod:`tirebench_plant.driver_node`) and :class:`~.driver_core.DriverCore`
runs with.  Invalid values are refused at construction, each problem naming
the parameter and its allowed values.

Command timeout t_out.  0 (auto) is what the simulated plant does in the same
pacing: 5 control periods for a real-time device, 0.5 s of wall clock for a
host-paced one (its lockstep default).  The device's watchdog must outlast
it, so that the driver's own 0 V answer reaches the device first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tirebench_model.calibration import LinearCalibration
from tirebench_model.velocity_estimator import VELOCITY_ESTIMATORS

#: Default command timeout with a host-paced device [s] (the plant's lockstep default).
HOST_PACED_COMMAND_TIMEOUT = 0.5
#: Default command timeout of a real-time device, in control periods (the plant's realtime default).
REALTIME_TIMEOUT_PERIODS = 5
#: The device watchdog timeouts the driver configures [s]: (shortest, longest).
WATCHDOG_LIMITS = (0.005, 10.0)


@dataclass(frozen=True)
class DriverSettings:
    """The driver node's own parameters (besides the bench set).

    Attributes:
        command_timeout: a command older than this no longer counts [s];
            0 = 5 periods for a real-time device, 0.5 s for a host-paced one.
        device_watchdog_timeout: the device's watchdog [s], configured at
            every connect; 0 = max(50 ms, 2 × command_timeout).
        velocity_estimator: ``kalman`` or ``difference``.
        velocity_bandwidth: ω_b of the Kalman speed estimator [rad/s].
        difference_window: n of the difference estimator [periods].
        acceleration_bandwidth: ω_b of the slower filters whose
            accelerations feed the μ estimate [rad/s].
        tire_counts_per_revolution, roller_counts_per_revolution: encoder
            resolution; 0 = what the device reports (otherwise a device
            reporting another resolution is refused).
        current_calibration, load_calibration, torque_calibration: raw → SI.
        over_current_limit: trip level [A]; 0 = 1.2 × the set's current_limit.
        tire_speed_limit, roller_speed_limit: over-speed trips [rad/s].
        reset_speed_tolerance: largest |measured − requested| speed for a
            reset on hardware that cannot be set [rad/s].
        encoder_angle_noise: the encoders' angle noise [rad RMS] the plausibility
            check allows for (0: quantisation only; :mod:`.sample_plausibility`).
        autostart: publish from the first connection (step 0, t = 0) without a reset.
    """

    command_timeout: float = 0.0
    device_watchdog_timeout: float = 0.0
    velocity_estimator: str = "kalman"
    velocity_bandwidth: float = 150.0
    difference_window: int = 8
    acceleration_bandwidth: float = 20.0
    tire_counts_per_revolution: int = 0
    roller_counts_per_revolution: int = 0
    current_calibration: LinearCalibration = LinearCalibration(10.0 / 4096.0, 2048.0, "A")
    load_calibration: LinearCalibration = LinearCalibration(1e-3, 0.0, "N")
    torque_calibration: LinearCalibration = LinearCalibration(1e-5, 0.0, "N·m")
    over_current_limit: float = 0.0
    tire_speed_limit: float = 200.0
    roller_speed_limit: float = 70.0
    reset_speed_tolerance: float = 0.5
    encoder_angle_noise: float = 0.0
    autostart: bool = False

    def problems(self) -> list[str]:
        found = []

        def check(name: str, ok: bool, allowed: str) -> None:
            if not ok:
                found.append(f"'{name}' = {getattr(self, name)!r}: allowed {allowed}")

        finite = math.isfinite
        check(
            "command_timeout",
            finite(self.command_timeout) and 0.0 <= self.command_timeout <= 10.0,
            "0 (auto) or a timeout in (0, 10] s",
        )
        check(
            "device_watchdog_timeout",
            finite(self.device_watchdog_timeout)
            and (
                self.device_watchdog_timeout == 0.0
                or WATCHDOG_LIMITS[0] <= self.device_watchdog_timeout <= WATCHDOG_LIMITS[1]
            ),
            f"0 (auto) or [{WATCHDOG_LIMITS[0]}, {WATCHDOG_LIMITS[1]}] s",
        )
        check(
            "velocity_estimator",
            self.velocity_estimator in VELOCITY_ESTIMATORS,
            f"one of {VELOCITY_ESTIMATORS}",
        )
        check(
            "velocity_bandwidth",
            finite(self.velocity_bandwidth) and self.velocity_bandwidth > 0,
            "a bandwidth > 0 rad/s (at most 2/T)",
        )
        check(
            "difference_window",
            isinstance(self.difference_window, int) and 1 <= self.difference_window <= 100_000,
            "an integer number of periods in [1, 100000]",
        )
        check(
            "acceleration_bandwidth",
            finite(self.acceleration_bandwidth) and self.acceleration_bandwidth > 0,
            "a bandwidth > 0 rad/s (at most 2/T)",
        )
        for name in ("tire_counts_per_revolution", "roller_counts_per_revolution"):
            value = getattr(self, name)
            check(
                name,
                isinstance(value, int) and 0 <= value <= 1 << 31,
                "0 (the device's) or counts in [1, 2^31]",
            )
        check(
            "over_current_limit",
            finite(self.over_current_limit) and self.over_current_limit >= 0,
            "0 (1.2 x current_limit) or a current > 0 A",
        )
        for name in ("tire_speed_limit", "roller_speed_limit"):
            check(
                name, finite(getattr(self, name)) and getattr(self, name) > 0, "a speed > 0 rad/s"
            )
        check(
            "reset_speed_tolerance",
            finite(self.reset_speed_tolerance) and self.reset_speed_tolerance >= 0,
            "a speed >= 0 rad/s",
        )
        check(
            "encoder_angle_noise",
            finite(self.encoder_angle_noise) and 0.0 <= self.encoder_angle_noise <= 1.0,
            "an angle noise in [0, 1] rad RMS",
        )
        if (
            finite(self.command_timeout)
            and finite(self.device_watchdog_timeout)
            and self.command_timeout > 0
            and self.device_watchdog_timeout > 0
            and self.device_watchdog_timeout <= self.command_timeout
        ):
            found.append(
                f"'device_watchdog_timeout' = {self.device_watchdog_timeout} s must exceed "
                f"'command_timeout' = {self.command_timeout} s (the driver answers 0 V itself "
                "first)"
            )
        return found

    def __post_init__(self) -> None:
        found = self.problems()
        if found:
            raise ValueError("invalid driver settings:\n  " + "\n  ".join(found))

    def command_timeout_for(self, period: float, host_paced: bool) -> float:
        """t_out [s] with a device of control period T = ``period`` [s] and its pacing."""
        if self.command_timeout:
            return self.command_timeout
        return HOST_PACED_COMMAND_TIMEOUT if host_paced else REALTIME_TIMEOUT_PERIODS * period
