"""The hardware driver node's parameter table: the link, the driver's settings, the clock (no ROS).

Every parameter is read-only (the driver runs one device session with them).
The driver node declares each from here (:mod:`tirebench_plant.driver_parameters`)
and ``tirebench launch --plant driver`` validates a launch's driver values with
the same records before anything starts; the settings are then checked
together (:func:`driver_settings`, :class:`tirebench_hardware.driver_settings.DriverSettings`:
e.g. the device watchdog must outlast the command timeout).
"""

from __future__ import annotations

from collections.abc import Mapping

from tirebench_hardware.driver_settings import WATCHDOG_LIMITS, DriverSettings
from tirebench_model.calibration import LinearCalibration
from tirebench_model.safety import DEFAULT_ROLLER_SPEED_LIMIT, DEFAULT_TIRE_SPEED_LIMIT
from tirebench_model.velocity_estimator import VELOCITY_ESTIMATORS
from tirebench_params.node_parameter import NodeParameter, ParameterDefault, ParameterTable
from tirebench_params.ranges import Range, non_negative, positive
from tirebench_plant.bench_parameter_table import bench_node_table
from tirebench_plant.device_simulator import default_link_path


def _seconds(name: str, default: float, description: str, high: float) -> NodeParameter[float]:
    return NodeParameter(name, default, description, Range("t", "s", low=0.0, high=high))


#: The driver's own parameters, in the order its documentation lists them.
DRIVER_SPECS: tuple[NodeParameter[ParameterDefault], ...] = (
    NodeParameter("device", str(default_link_path()), "serial device or symlink"),
    NodeParameter(
        "baudrate",
        921600,
        "line rate (ignored by USB CDC and ptys) [bit/s]",
        Range("baud", "bit/s", low=1, high=100_000_000, integer=True),
    ),
    _seconds("command_timeout", 0.0, "0 = auto [s]", 10.0),
    _seconds("device_watchdog_timeout", 0.0, "0 = auto [s]", WATCHDOG_LIMITS[1]),
    NodeParameter("velocity_estimator", "kalman", "speed estimator", VELOCITY_ESTIMATORS),
    NodeParameter(
        "velocity_bandwidth", 150.0, "Kalman bandwidth [rad/s]", positive("ω_b", "rad/s")
    ),
    NodeParameter(
        "difference_window",
        8,
        "difference window [periods]",
        Range("n", "", low=1, high=100_000, integer=True),
    ),
    NodeParameter("acceleration_bandwidth", 20.0, "mu filters [rad/s]", positive("ω_a", "rad/s")),
    NodeParameter(
        "tire_counts_per_revolution",
        0,
        "0 = the device's",
        Range("N1", "", low=0, high=2**31, integer=True),
    ),
    NodeParameter(
        "roller_counts_per_revolution",
        0,
        "0 = the device's",
        Range("N2", "", low=0, high=2**31, integer=True),
    ),
    NodeParameter("current_sensor.gain", 10.0 / 4096.0, "[A/count]"),
    NodeParameter("current_sensor.offset", 2048.0, "[counts]"),
    NodeParameter("load_cell.gain", 1e-3, "[N/count]"),
    NodeParameter("load_cell.offset", 0.0, "[counts]"),
    NodeParameter("torque_sensor.gain", 1e-5, "[N m/count]"),
    NodeParameter("torque_sensor.offset", 0.0, "[counts]"),
    NodeParameter(
        "over_current_limit", 0.0, "0 = 1.2 x current_limit [A]", non_negative("i_trip", "A")
    ),
    NodeParameter(
        "tire_speed_limit", DEFAULT_TIRE_SPEED_LIMIT, "trip [rad/s]", positive("ω1_trip", "rad/s")
    ),
    NodeParameter(
        "roller_speed_limit",
        DEFAULT_ROLLER_SPEED_LIMIT,
        "trip [rad/s]",
        positive("ω2_trip", "rad/s"),
    ),
    NodeParameter("reset_speed_tolerance", 0.5, "[rad/s]", non_negative("Δω_reset", "rad/s")),
    NodeParameter(
        "encoder_angle_noise",
        0.0,
        "encoder angle noise [rad RMS]",
        Range("σ_θ", "rad", low=0.0, high=1.0),
    ),
    NodeParameter(
        "reconnect_interval", 0.2, "[s]", Range("t_re", "s", low=0.0, high=60.0, low_open=True)
    ),
    NodeParameter(
        "link_timeout", 1.0, "[s]", Range("t_link", "s", low=0.0, high=60.0, low_open=True)
    ),
    NodeParameter("autostart", False, "publish without a reset"),
    NodeParameter("publish_clock", True, "publish /clock with the bench time"),
)


def driver_table() -> ParameterTable:
    """Every parameter the driver node declares: these, the bench's, the runtime's."""
    return bench_node_table("driver", DRIVER_SPECS)


#: The driver's own parameter names, the runtime's with them (the bench set's keys aside).
OWN_PARAMETERS = driver_table().names()


def driver_settings(values: Mapping[str, object]) -> DriverSettings:
    """The driver's settings from its parameter values (the table's defaults for the rest).

    Raises:
        ValueError: a setting, or a combination (the watchdog within the command timeout), that
            the driver does not take.
    """
    defaults = {spec.name: spec.default for spec in DRIVER_SPECS}
    given = {**defaults, **values}

    def real(name: str) -> float:
        value = given[name]
        assert isinstance(value, int | float)  # the table's check comes first
        return float(value)

    def whole(name: str) -> int:
        value = given[name]
        assert isinstance(value, int)
        return value

    return DriverSettings(
        command_timeout=real("command_timeout"),
        device_watchdog_timeout=real("device_watchdog_timeout"),
        velocity_estimator=str(given["velocity_estimator"]),
        velocity_bandwidth=real("velocity_bandwidth"),
        difference_window=whole("difference_window"),
        acceleration_bandwidth=real("acceleration_bandwidth"),
        tire_counts_per_revolution=whole("tire_counts_per_revolution"),
        roller_counts_per_revolution=whole("roller_counts_per_revolution"),
        current_calibration=LinearCalibration(
            real("current_sensor.gain"), real("current_sensor.offset"), "A"
        ),
        load_calibration=LinearCalibration(real("load_cell.gain"), real("load_cell.offset"), "N"),
        torque_calibration=LinearCalibration(
            real("torque_sensor.gain"), real("torque_sensor.offset"), "N m"
        ),
        over_current_limit=real("over_current_limit"),
        tire_speed_limit=real("tire_speed_limit"),
        roller_speed_limit=real("roller_speed_limit"),
        reset_speed_tolerance=real("reset_speed_tolerance"),
        encoder_angle_noise=real("encoder_angle_noise"),
        autostart=bool(given["autostart"]),
    )
