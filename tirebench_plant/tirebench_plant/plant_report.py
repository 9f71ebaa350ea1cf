"""How the bench reports itself on ROS: one ``PlantState`` and one plant diagnostic, for both
plants.

The simulated plant (:mod:`tirebench_plant.plant_node`) and the hardware
driver (:mod:`tirebench_plant.driver_node`) publish the same message with the
same flags, counters and derived quantities (v, s, λ of MODEL.md §1) and the
same "tirebench: plant" diagnostic (level and message from the safety
supervisor's state), so every consumer works unchanged on either.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from tirebench_msgs.msg import PlantState
from tirebench_plant.kinematics import slip_ratio
from tirebench_plant.parameters import BenchParameters
from tirebench_plant.safety import SafetyCounters, SafetyLimits, SafetyStatus

PLANT_DIAGNOSTIC_NAME = "tirebench: plant"


def stamp_from_seconds(seconds: float) -> Time:
    nanoseconds = round(seconds * 1e9)
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def plant_state_message(
    *,
    params: BenchParameters,
    step: int,
    time: float,
    tire_speed: float,
    roller_speed: float,
    current: float,
    status: SafetyStatus,
    applied_voltage: float,
    counters: SafetyCounters,
    emergency_stop_latched: bool,
    over_current_tripped: bool,
    over_speed_tripped: bool,
    friction_coefficient: float,
    friction_source: int,
    normal_load: float,
    mean_bristle_deflection: float = 0.0,
) -> PlantState:
    """A ``PlantState`` with v = R2·ω2, s = R2·ω2 − R1·ω1 and λ (MODEL.md §1) derived from the
    speeds.

    ``status`` is the safety decision in force over the period that ended
    at ``time``; ``applied_voltage`` what reached the armature over it (the
    simulator's: the decision's; the hardware's: what the device reports).
    """
    r1, r2 = params.tire_radius, params.roller_radius
    message = PlantState(
        step=int(step),
        tire_speed=float(tire_speed),
        roller_speed=float(roller_speed),
        current=float(current),
        commanded_voltage=float(status.commanded_voltage),
        applied_voltage=float(applied_voltage),
        roller_surface_speed=r2 * float(roller_speed),
        slip_velocity=r2 * float(roller_speed) - r1 * float(tire_speed),
        slip_ratio=float(slip_ratio(tire_speed, roller_speed, r1, r2)),
        friction_coefficient=float(friction_coefficient),
        friction_source=int(friction_source),
        normal_load=float(normal_load),
        mean_bristle_deflection=float(mean_bristle_deflection),
        command_timeout=bool(status.command_timeout),
        emergency_stop_latched=bool(emergency_stop_latched),
        voltage_clipped=bool(status.voltage_clipped),
        command_rejected=bool(status.command_rejected),
        over_current_tripped=bool(over_current_tripped),
        over_speed_tripped=bool(over_speed_tripped),
        clipped_commands=counters.clipped_commands,
        rejected_commands=counters.rejected_commands,
        timed_out_steps=counters.timed_out_steps,
    )
    message.header.stamp = stamp_from_seconds(time)
    return message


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
    values: Mapping[str, Any],
    hardware_id: str,
) -> DiagnosticStatus:
    """The "tirebench: plant" status: OK running / waiting, WARN e-stop or no command, ERROR
    tripped."""
    level = DiagnosticStatus.OK
    message = "running" if running else "waiting for reset"
    if emergency_stop_latched:
        level, message = DiagnosticStatus.WARN, "e-stop latched: 0 V"
    if tripped:
        level, message = DiagnosticStatus.ERROR, f"tripped, 0 V until reset: {trip_reason}"
    elif command_timeout and running and not awaiting_first_command:
        level, message = DiagnosticStatus.WARN, "no valid command within the timeout: 0 V"
    return DiagnosticStatus(
        level=level,
        name=PLANT_DIAGNOSTIC_NAME,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
    )
