"""The hardware driver node's own ROS parameters: the link, the driver's settings, the clock.

Declared read-only with their defaults (:func:`declare_driver_parameters`),
in the order the driver node's documentation lists them
(:mod:`tirebench_plant.driver_node`); the driver's settings are checked as
one (:class:`tirebench_hardware.driver_core.DriverSettings`), a bad value
stopping the node with the parameter's name and its allowed values.  The
three trips are held at their ratings first (:func:`hold_at_rating`).
"""

from __future__ import annotations

from dataclasses import dataclass

from rclpy.node import Node

from tirebench_hardware.driver_core import DriverSettings
from tirebench_model.calibration import LinearCalibration
from tirebench_model.parameters import BenchParameters
from tirebench_model.safety import DEFAULT_ROLLER_SPEED_LIMIT, DEFAULT_TIRE_SPEED_LIMIT
from tirebench_node import node_runtime
from tirebench_node.node_parameters import declare
from tirebench_params.ranges import ParameterError
from tirebench_plant.bench_parameters import hold_at_rating
from tirebench_plant.device_simulator import default_link_path

OWN_PARAMETERS = (
    "device",
    "baudrate",
    "command_timeout",
    "device_watchdog_timeout",
    "velocity_estimator",
    "velocity_bandwidth",
    "difference_window",
    "acceleration_bandwidth",
    "tire_counts_per_revolution",
    "roller_counts_per_revolution",
    "current_sensor.gain",
    "current_sensor.offset",
    "load_cell.gain",
    "load_cell.offset",
    "torque_sensor.gain",
    "torque_sensor.offset",
    "over_current_limit",
    "tire_speed_limit",
    "roller_speed_limit",
    "reset_speed_tolerance",
    "encoder_angle_noise",
    "reconnect_interval",
    "link_timeout",
    "autostart",
    "publish_clock",
) + node_runtime.RUNTIME_PARAMETERS


@dataclass(frozen=True)
class DriverNodeParameters:
    """What the driver node runs with, besides the bench set.

    Attributes:
        device: the serial device (or its symlink).
        baudrate: the line rate [bit/s] (ignored by USB CDC and ptys).
        settings: the driver's own settings.
        reconnect_interval: between connection attempts [s].
        link_timeout: no valid frame this long: the link is lost [s].
        publish_clock: publish ``/clock`` with the bench time.
    """

    device: str
    baudrate: int
    settings: DriverSettings
    reconnect_interval: float
    link_timeout: float
    publish_clock: bool


def declare_driver_parameters(node: Node, params: BenchParameters) -> DriverNodeParameters:
    """Declare the driver node's own parameters (read-only); their values.

    Raises:
        ParameterError: a driver setting is not allowed.
    """
    for name, default, rating in (
        ("tire_speed_limit", DEFAULT_TIRE_SPEED_LIMIT, "tire_speed_rating"),
        ("roller_speed_limit", DEFAULT_ROLLER_SPEED_LIMIT, "roller_speed_rating"),
        ("over_current_limit", 0.0, "driver_current_rating"),
    ):
        hold_at_rating(node, name, default, rating, params)
    device = str(declare(node, "device", str(default_link_path()), "serial device or symlink"))
    baudrate = int(declare(node, "baudrate", 921600, "line rate (ignored by USB CDC and ptys)"))
    settings = _declare_settings(node)
    return DriverNodeParameters(
        device=device,
        baudrate=baudrate,
        settings=settings,
        reconnect_interval=float(declare(node, "reconnect_interval", 0.2, "[s]")),
        link_timeout=float(declare(node, "link_timeout", 1.0, "[s]")),
        publish_clock=bool(
            declare(node, "publish_clock", True, "publish /clock with the bench time")
        ),
    )


def _declare_settings(node: Node) -> DriverSettings:
    """The :class:`DriverSettings` parameters, checked together."""
    try:
        return DriverSettings(
            command_timeout=float(declare(node, "command_timeout", 0.0, "0 = auto [s]")),
            device_watchdog_timeout=float(
                declare(node, "device_watchdog_timeout", 0.0, "0 = auto [s]")
            ),
            velocity_estimator=str(
                declare(node, "velocity_estimator", "kalman", "kalman | difference")
            ),
            velocity_bandwidth=float(
                declare(node, "velocity_bandwidth", 150.0, "Kalman bandwidth [rad/s]")
            ),
            difference_window=int(
                declare(node, "difference_window", 8, "difference window [periods]")
            ),
            acceleration_bandwidth=float(
                declare(node, "acceleration_bandwidth", 20.0, "mu filters [rad/s]")
            ),
            tire_counts_per_revolution=int(
                declare(node, "tire_counts_per_revolution", 0, "0 = the device's")
            ),
            roller_counts_per_revolution=int(
                declare(node, "roller_counts_per_revolution", 0, "0 = the device's")
            ),
            current_calibration=LinearCalibration(
                float(declare(node, "current_sensor.gain", 10.0 / 4096.0, "[A/count]")),
                float(declare(node, "current_sensor.offset", 2048.0, "[counts]")),
                "A",
            ),
            load_calibration=LinearCalibration(
                float(declare(node, "load_cell.gain", 1e-3, "[N/count]")),
                float(declare(node, "load_cell.offset", 0.0, "[counts]")),
                "N",
            ),
            torque_calibration=LinearCalibration(
                float(declare(node, "torque_sensor.gain", 1e-5, "[N m/count]")),
                float(declare(node, "torque_sensor.offset", 0.0, "[counts]")),
                "N m",
            ),
            over_current_limit=float(
                declare(node, "over_current_limit", 0.0, "0 = 1.2 x current_limit [A]")
            ),
            tire_speed_limit=float(
                declare(node, "tire_speed_limit", DEFAULT_TIRE_SPEED_LIMIT, "trip [rad/s]")
            ),
            roller_speed_limit=float(
                declare(node, "roller_speed_limit", DEFAULT_ROLLER_SPEED_LIMIT, "trip [rad/s]")
            ),
            reset_speed_tolerance=float(declare(node, "reset_speed_tolerance", 0.5, "[rad/s]")),
            encoder_angle_noise=float(
                declare(node, "encoder_angle_noise", 0.0, "encoder angle noise [rad RMS]")
            ),
            autostart=bool(declare(node, "autostart", False, "publish without a reset")),
        )
    except ValueError as error:
        raise ParameterError([str(error)]) from error
