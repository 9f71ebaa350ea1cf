"""How the bench reports itself on ROS: one ``PlantState`` and one plant diagnostic for both.

The simulated plant (:mod:`tirebench_plant.plant_node`) and the hardware
driver (:mod:`tirebench_plant.driver_node`) publish the same message with the
same flags, counters and derived quantities (v, s, λ of docs/model.md §1) and the
same "tirebench: plant" diagnostic (level and message from the safety
supervisor's state), so every consumer works unchanged on either.
"""

from __future__ import annotations

from collections.abc import Mapping

from diagnostic_msgs.msg import DiagnosticStatus

from tirebench_model.bench_sample import BenchSample, MessageValue
from tirebench_model.parameters import BenchParameters
from tirebench_model.safety import SafetyLimits
from tirebench_msgs.msg import PlantState
from tirebench_node import diagnostics
from tirebench_node.diagnostics import diagnostic_status
from tirebench_node.stamps import stamp_from_seconds

PLANT_DIAGNOSTIC_NAME = "tirebench: plant"

#: PlantState's field → the Python type rosidl asserts for it (numpy scalars, enums and the
#: ints of a float field are converted), from the message's own field types.
_FIELD_TYPES: dict[str, type[MessageValue]] = {
    name: float if kind in ("double", "float") else bool if kind == "boolean" else int
    for name, kind in PlantState.get_fields_and_field_types().items()
    if name != "header"
}


def _not_a_field(name: str) -> ValueError:
    return ValueError(
        f"bench sample field {name!r} is not a PlantState field (fields: "
        f"{', '.join(_FIELD_TYPES)}); add it to tirebench_msgs/msg/PlantState.msg or mark "
        "it NOT_IN_MESSAGE in tirebench_model.bench_sample"
    )


def plant_state_message(
    sample: BenchSample, params: BenchParameters, into: PlantState | None = None
) -> PlantState:
    """The ``PlantState`` of ``sample``: its fields by name, v, s and λ (docs/model.md §1) derived
    with the bench's radii, the header stamped with t_k.  The run identity and
    command-admission fields are left to the node.

    ``into``: a message to fill instead of a new one (a publisher's pre-allocated message:
    rclpy serialises at ``publish``, so one object per publisher is reused every step).  Every
    field the sample carries and the stamp are overwritten.
    """
    fields = sample.message_fields(params.tire_radius, params.roller_radius)
    try:
        converted = {name: _FIELD_TYPES[name](value) for name, value in fields.items()}
    except KeyError as missing:
        raise _not_a_field(str(missing.args[0])) from None
    if into is None:
        message = PlantState(**converted)
        message.header.stamp = stamp_from_seconds(sample.time)
        return message
    for name, value in converted.items():
        setattr(into, name, value)
    stamp = into.header.stamp
    nanoseconds = round(sample.time * 1e9)
    stamp.sec, stamp.nanosec = divmod(nanoseconds, 1_000_000_000)
    return into


def limit_values(limits: SafetyLimits) -> dict[str, str]:
    """The trip limits in force (diagnostic values): the run verdict reports value against limit."""
    return {
        "over_current_limit": repr(limits.current_limit),
        "tire_speed_limit": repr(limits.tire_speed_limit),
        "roller_speed_limit": repr(limits.roller_speed_limit),
    }


def plant_diagnostic_status(
    *,
    running: bool,
    emergency_stop_latched: bool,
    tripped: bool,
    trip_reason: str,
    command_timeout: bool,
    awaiting_first_command: bool,
    values: Mapping[str, object],
    hardware_id: str,
) -> DiagnosticStatus:
    """The "tirebench: plant" status: OK running / waiting, WARN e-stop or no command, ERROR
    tripped."""
    level = diagnostics.OK
    message = "running" if running else "waiting for reset"
    if emergency_stop_latched:
        level, message = diagnostics.WARN, "e-stop latched: 0 V"
    if tripped:
        level, message = diagnostics.ERROR, f"tripped, 0 V until reset: {trip_reason}"
    elif command_timeout and running and not awaiting_first_command:
        level, message = diagnostics.WARN, "no valid command within the timeout: 0 V"
    return diagnostic_status(
        level=level,
        name=PLANT_DIAGNOSTIC_NAME,
        message=message,
        hardware_id=hardware_id,
        values=values,
    )
