"""The bench's safety rules (tirebench_model.safety), without ROS."""

from __future__ import annotations

import math

import pytest

from tirebench_model.safety import SafetyLimits, SafetySupervisor

LIMITS = SafetyLimits(
    supply_voltage=24.0,
    current_limit=3.0,
    tire_speed_limit=200.0,
    roller_speed_limit=70.0,
    command_timeout=0.01,
)


@pytest.fixture
def supervisor() -> SafetySupervisor:
    return SafetySupervisor(LIMITS)


def test_no_command_means_zero_volts(supervisor):
    status = supervisor.decide(now=0.0)
    assert status.applied_voltage == 0.0 and status.command_timeout


def test_valid_command_is_applied_until_it_times_out(supervisor):
    supervisor.receive_command(5.5, now=1.0)
    assert supervisor.decide(1.005).applied_voltage == 5.5
    late = supervisor.decide(1.0 + LIMITS.command_timeout + 1e-9)
    assert late.applied_voltage == 0.0 and late.command_timeout
    assert late.commanded_voltage == 5.5  # what was asked is still reported


@pytest.mark.parametrize("command,expected", [(30.0, 24.0), (-1e9, -24.0), (24.0, 24.0)])
def test_over_voltage_is_clipped_and_counted(supervisor, command, expected):
    supervisor.receive_command(command, now=0.0)
    status = supervisor.decide(0.0)
    assert status.applied_voltage == expected
    assert status.voltage_clipped == (abs(command) > 24.0)
    assert supervisor.counters.clipped_commands == (1 if abs(command) > 24.0 else 0)


@pytest.mark.parametrize("command", [math.nan, math.inf, -math.inf])
def test_non_finite_command_gives_zero_not_the_last_voltage(supervisor, command):
    supervisor.receive_command(12.0, now=0.0)
    supervisor.receive_command(command, now=0.001)
    status = supervisor.decide(0.002)
    assert status.applied_voltage == 0.0 and status.command_rejected
    assert supervisor.counters.rejected_commands == 1


def test_emergency_stop_latches_until_cleared(supervisor):
    supervisor.set_emergency_stop(True)
    for k in range(5):
        supervisor.receive_command(10.0, now=k * 1e-3)
        status = supervisor.decide(k * 1e-3)
        assert status.applied_voltage == 0.0 and status.emergency_stop_latched
    supervisor.reset()  # a bench reset does not clear the e-stop
    supervisor.receive_command(10.0, now=1.0)
    assert supervisor.decide(1.0).applied_voltage == 0.0
    supervisor.set_emergency_stop(False)
    assert supervisor.decide(1.0).applied_voltage == 10.0


@pytest.mark.parametrize(
    "current,tire,roller,flag",
    [
        (3.5, 0.0, 0.0, "over_current_tripped"),
        (-3.01, 0.0, 0.0, "over_current_tripped"),
        (0.0, 250.0, 0.0, "over_speed_tripped"),
        (0.0, 0.0, -71.0, "over_speed_tripped"),
        (math.nan, 0.0, 0.0, "over_current_tripped"),
    ],
)
def test_trips_latch_zero_volts_until_reset(supervisor, current, tire, roller, flag):
    supervisor.check_measurements(current, tire, roller)
    supervisor.check_measurements(0.0, 0.0, 0.0)  # back in range: still tripped
    supervisor.receive_command(10.0, now=0.0)
    status = supervisor.decide(0.0)
    assert status.applied_voltage == 0.0 and getattr(status, flag)
    assert supervisor.trip_reason
    supervisor.reset()
    supervisor.receive_command(10.0, now=0.0)
    assert supervisor.decide(0.0).applied_voltage == 10.0


def test_in_range_measurements_do_not_trip(supervisor):
    supervisor.check_measurements(2.99, -199.0, 69.0)
    assert not supervisor.tripped


def test_invalid_limits_are_rejected():
    with pytest.raises(ValueError, match="command_timeout"):
        SafetyLimits(24.0, 3.0, 200.0, 70.0, command_timeout=0.0)
