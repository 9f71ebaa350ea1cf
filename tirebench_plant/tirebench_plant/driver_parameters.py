"""The hardware driver node's own ROS parameters declared on its node: link, settings, clock.

What each is — default, meaning, range — is the driver's table
(:mod:`tirebench_plant.driver_parameter_table`, ROS-free: the launcher checks a
launch with it); here each is declared read-only (:func:`declare_driver_parameters`),
in the order the driver node's documentation lists them
(:mod:`tirebench_plant.driver_node`), and the driver's settings are checked as
one (:func:`~tirebench_plant.driver_parameter_table.driver_settings`), a bad
value stopping the node with the parameter's name and its allowed values.
The three trips are held at their ratings first (:func:`hold_at_rating`).
"""

from __future__ import annotations

from dataclasses import dataclass

from rclpy.node import Node

from tirebench_hardware.driver_core import DriverSettings
from tirebench_model.parameters import BenchParameters
from tirebench_model.safety import DEFAULT_ROLLER_SPEED_LIMIT, DEFAULT_TIRE_SPEED_LIMIT
from tirebench_node.node_parameters import declare_parameter
from tirebench_params.ranges import ParameterError
from tirebench_plant.bench_parameters import hold_at_rating
from tirebench_plant.driver_parameter_table import DRIVER_SPECS, OWN_PARAMETERS, driver_settings

__all__ = ["OWN_PARAMETERS", "DriverNodeParameters", "declare_driver_parameters"]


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
    """Declare the driver node's own parameters (read-only, from its table); their values.

    Raises:
        ParameterError: a driver setting is not allowed.
    """
    for name, default, rating in (
        ("tire_speed_limit", DEFAULT_TIRE_SPEED_LIMIT, "tire_speed_rating"),
        ("roller_speed_limit", DEFAULT_ROLLER_SPEED_LIMIT, "roller_speed_rating"),
        ("over_current_limit", 0.0, "driver_current_rating"),
    ):
        hold_at_rating(node, name, default, rating, params)
    values = {spec.name: declare_parameter(node, spec) for spec in DRIVER_SPECS}
    try:
        settings: DriverSettings = driver_settings(values)
    except ValueError as error:
        raise ParameterError([str(error)]) from error
    baudrate, reconnect, link_timeout = (
        values["baudrate"],
        values["reconnect_interval"],
        values["link_timeout"],
    )
    # Declared after the table's check: of the default's type.
    assert isinstance(baudrate, int) and isinstance(reconnect, float)
    assert isinstance(link_timeout, float)
    return DriverNodeParameters(
        device=str(values["device"]),
        baudrate=baudrate,
        settings=settings,
        reconnect_interval=reconnect,
        link_timeout=link_timeout,
        publish_clock=bool(values["publish_clock"]),
    )
