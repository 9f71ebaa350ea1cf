"""One sample of the bench, simulated or hardware: what ``PlantState`` carries (docs/model.md §1).

The simulated plant (:mod:`tirebench_plant.plant_node`) and the hardware
driver (:class:`tirebench_hardware.driver_core.PlantSample`, a
:class:`BenchSample` with the device's counters) fill the same record;
:func:`tirebench_plant.plant_report.plant_state_message` turns it into the
message in one place.

A field of this record is a field of ``PlantState`` of the same name unless
its metadata says ``in_message=False`` (the time goes to the header stamp,
the safety status and counters are spread into their flags and counts).  A
new measured quantity is therefore one field here, one in the ``.msg`` and
its value where each plant measures it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from tirebench_model.kinematics import slip_ratio_of_floats, slip_velocity
from tirebench_model.safety import SafetyCounters, SafetyStatus

#: Metadata of a record field that is not a message field of the same name.
NOT_IN_MESSAGE = {"in_message": False}

#: The supervisor's status fields a sample carries as PlantState flags (the rest are the
#: sample's own latched states or its applied voltage).
STATUS_FIELDS = ("commanded_voltage", "voltage_clipped", "command_rejected")
#: The supervisor's counters PlantState carries (late commands are the plant's diagnostic).
COUNTER_FIELDS = ("clipped_commands", "rejected_commands", "timed_out_steps")

MessageValue = float | int | bool


@dataclass(frozen=True, kw_only=True, slots=True)
class BenchSample:
    """The bench at t_k, after the period that ended there (docs/model.md symbols; SI units).

    Attributes:
        step, time: plant step k and bench time t_k [s].
        tire_speed, roller_speed: ω1, ω2 [rad/s].
        current: i, armature current [A].
        applied_voltage: what reached the armature over the period ending at t_k [V]
            (the simulator's: the decision's; the hardware's: what the device reports).
        status: the safety decision in force over that period.
        emergency_stop_latched, over_current_tripped, over_speed_tripped: latched states at t_k.
        counters: the supervisor's counters at t_k.
        friction_coefficient, friction_source: μ [-] and how it was obtained
            (PlantState FRICTION_*).
        normal_load: F_n [N].
        mean_bristle_deflection: mean z over the contact patch [m]; 0 for static maps.
        speed_estimate_reinitialising: ω1, ω2 come from encoder estimators that restarted or
            were re-referenced (a jump, a stall) and are still settling (hardware only;
            :mod:`tirebench_hardware.sample_plausibility`).  Always False simulated.
        sample_rate_implausible: the device streams far faster than its declared period, so
            speeds from its counts are wrong by that factor (hardware only).
    """

    step: int
    time: float = field(metadata=NOT_IN_MESSAGE)
    tire_speed: float
    roller_speed: float
    current: float
    applied_voltage: float
    status: SafetyStatus = field(metadata=NOT_IN_MESSAGE)
    emergency_stop_latched: bool
    over_current_tripped: bool
    over_speed_tripped: bool
    counters: SafetyCounters = field(metadata=NOT_IN_MESSAGE)
    friction_coefficient: float
    friction_source: int
    normal_load: float
    mean_bristle_deflection: float = 0.0
    speed_estimate_reinitialising: bool = False
    sample_rate_implausible: bool = False

    @property
    def command_timeout(self) -> bool:
        """No valid command within the timeout: 0 V applied over the period."""
        return self.status.command_timeout

    def message_fields(self, tire_radius: float, roller_radius: float) -> dict[str, MessageValue]:
        """PlantState's measured fields by name, with v = R2·ω2, s = R2·ω2 − R1·ω1 and λ
        derived from the speeds and the radii R1, R2 [m] (docs/model.md §1).

        The run identity and command-admission fields (run_id, sample_token, command_conflict,
        foreign/unauthenticated/duplicate commands) are the node's, not the bench's, and are
        not here.
        """
        # Once per plant step: plain attribute reads, the names listed once per record class.
        values: dict[str, MessageValue] = {
            name: getattr(self, name) for name in _message_field_names(type(self))
        }
        status, counters = self.status, self.counters
        for name in STATUS_FIELDS:
            values[name] = getattr(status, name)
        for name in COUNTER_FIELDS:
            values[name] = getattr(counters, name)
        values["command_timeout"] = self.command_timeout
        tire_speed, roller_speed = float(self.tire_speed), float(self.roller_speed)
        values["roller_surface_speed"] = roller_radius * roller_speed
        values["slip_velocity"] = slip_velocity(
            tire_speed, roller_speed, tire_radius, roller_radius
        )
        values["slip_ratio"] = slip_ratio_of_floats(
            tire_speed, roller_speed, tire_radius, roller_radius
        )
        return values


_MESSAGE_FIELD_NAMES: dict[type[BenchSample], tuple[str, ...]] = {}


def _message_field_names(record: type[BenchSample]) -> tuple[str, ...]:
    """The fields of ``record`` (BenchSample or a subclass) that are PlantState fields."""
    names = _MESSAGE_FIELD_NAMES.get(record)
    if names is None:
        names = tuple(
            f.name for f in dataclasses.fields(record) if f.metadata.get("in_message", True)
        )
        _MESSAGE_FIELD_NAMES[record] = names
    return names
