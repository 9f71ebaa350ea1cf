"""The PlantState and plant diagnostic shared by the simulated plant and the hardware driver."""

from __future__ import annotations

import dataclasses

import pytest
from diagnostic_msgs.msg import DiagnosticStatus

from tirebench_hardware.friction_estimate import FrictionSource
from tirebench_model.bench_sample import BenchSample
from tirebench_model.parameters import load_parameter_set
from tirebench_model.safety import SafetyCounters, SafetyStatus
from tirebench_msgs.msg import PlantState
from tirebench_node.stamps import stamp_from_seconds
from tirebench_plant.plant_report import plant_diagnostic_status, plant_state_message


def bench_sample(**given: object) -> BenchSample:
    """A sample with ``given`` and every other field zero (a field added later is 0 here)."""
    zeros: dict[str, object] = {f.name: 0 for f in dataclasses.fields(BenchSample)}
    zeros.update(status=SafetyStatus(), counters=SafetyCounters())
    return BenchSample(**(zeros | given))  # type: ignore[arg-type]


def test_friction_sources_are_the_message_constants() -> None:
    assert FrictionSource.SIMULATED == PlantState.FRICTION_SIMULATED
    assert FrictionSource.ESTIMATED == PlantState.FRICTION_ESTIMATED
    assert FrictionSource.MEASURED == PlantState.FRICTION_MEASURED


def test_plant_state_derives_speed_slip_and_ratio_and_carries_the_flags() -> None:
    params = load_parameter_set("bench")
    status = SafetyStatus(commanded_voltage=30.0, applied_voltage=24.0, voltage_clipped=True)
    sample = bench_sample(
        step=7,
        time=1.2345,
        tire_speed=70.0,
        roller_speed=22.0,
        current=0.8,
        status=status,
        applied_voltage=23.9,
        counters=SafetyCounters(clipped_commands=2, rejected_commands=1, timed_out_steps=3),
        emergency_stop_latched=False,
        over_current_tripped=True,
        over_speed_tripped=False,
        friction_coefficient=-0.12,
        friction_source=FrictionSource.MEASURED,
        normal_load=43.0,
    )
    message = plant_state_message(sample, params)
    v = 0.36 * 22.0
    s = v - 0.12 * 70.0
    assert message.roller_surface_speed == pytest.approx(v)
    assert message.slip_velocity == pytest.approx(s)
    assert message.slip_ratio == pytest.approx(
        s / max(v, 0.12 * 70.0)
    )  # docs/model.md §1: traction, s < 0
    assert (message.commanded_voltage, message.applied_voltage) == (30.0, 23.9)
    assert message.voltage_clipped and message.over_current_tripped and not message.command_timeout
    assert (message.clipped_commands, message.rejected_commands, message.timed_out_steps) == (
        2,
        1,
        3,
    )
    assert (
        message.friction_source == PlantState.FRICTION_MEASURED
        and message.mean_bristle_deflection == 0.0
    )
    assert (message.header.stamp.sec, message.header.stamp.nanosec) == (1, 234_500_000)
    assert stamp_from_seconds(2.0000000004).nanosec == 0


def test_a_reused_message_is_refilled_exactly_as_a_new_one() -> None:
    """The plant and the driver publish one pre-allocated PlantState per publisher (issue 18)."""
    params = load_parameter_set("bench")
    first = bench_sample(
        step=3,
        time=0.25,
        tire_speed=80.0,
        roller_speed=25.0,
        over_speed_tripped=True,
        speed_estimate_reinitialising=True,
        status=SafetyStatus(command_timeout=True),
        counters=SafetyCounters(timed_out_steps=9),
    )
    second = bench_sample(step=4, time=1.2345, tire_speed=70.0, roller_speed=22.0, current=0.8)
    reused = PlantState()
    assert plant_state_message(first, params, reused) is reused
    assert reused == plant_state_message(first, params)
    plant_state_message(second, params, reused)
    fresh = plant_state_message(second, params)
    assert reused == fresh and not reused.over_speed_tripped and not reused.command_timeout
    assert not reused.speed_estimate_reinitialising and reused.timed_out_steps == 0
    assert (reused.header.stamp.sec, reused.header.stamp.nanosec) == (1, 234_500_000)


@pytest.mark.parametrize(
    "state, level, text",
    [
        (dict(running=False), DiagnosticStatus.OK, "waiting for reset"),
        (dict(running=True), DiagnosticStatus.OK, "running"),
        (dict(running=True, command_timeout=True), DiagnosticStatus.WARN, "no valid command"),
        (
            dict(running=True, command_timeout=True, awaiting_first_command=True),
            DiagnosticStatus.OK,
            "running",
        ),
        (dict(running=True, emergency_stop_latched=True), DiagnosticStatus.WARN, "e-stop latched"),
        (
            dict(
                running=True, emergency_stop_latched=True, tripped=True, trip_reason="over-current"
            ),
            DiagnosticStatus.ERROR,
            "tripped, 0 V until reset: over-current",
        ),
    ],
)
def test_plant_diagnostic_level_follows_the_supervisor(
    state: dict, level: bytes, text: str
) -> None:
    arguments = dict(
        running=False,
        emergency_stop_latched=False,
        tripped=False,
        trip_reason="",
        command_timeout=False,
        awaiting_first_command=False,
        values={"mode": "hardware"},
        hardware_id="bench",
    )
    arguments.update(state)
    status = plant_diagnostic_status(**arguments)
    assert status.level == level and text in status.message and status.name == "tirebench: plant"
    assert [(kv.key, kv.value) for kv in status.values] == [("mode", "hardware")]


#: PlantState's fields the node sets itself (run identity and command admission, docs/model.md
#: §5.1).
NODE_FIELDS = {
    "run_id",
    "sample_token",
    "command_conflict",
    "foreign_commands",
    "duplicate_commands",
    "unauthenticated_commands",
}


def test_every_plant_state_field_comes_from_the_bench_sample_or_the_node() -> None:
    """A field added to PlantState.msg that no plant fills fails here (it would publish 0)."""
    sample = bench_sample(step=1, tire_speed=1.0, roller_speed=1.0, normal_load=43.0)
    carried = set(sample.message_fields(0.12, 0.36))
    assert carried.isdisjoint(NODE_FIELDS)
    assert carried | NODE_FIELDS | {"header"} == set(PlantState.get_fields_and_field_types())
