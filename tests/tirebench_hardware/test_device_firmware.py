"""The firmware model: the watchdog and its stop mode, command handling, faults, sensors, pacing.

These are the requirements docs/hardware_protocol.md §5 puts on the real
firmware, checked on the model the device simulator runs (no pty, no threads:
the test owns the clock).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tirebench_hardware import protocol as P
from tirebench_hardware.device_firmware import DeviceConfig, DeviceFirmware
from tirebench_hardware.fault_injection import FrameCorruption, StreamCorruptor
from tirebench_model.calibration import LinearCalibration
from tirebench_model.parameters import load_parameter_set
from tirebench_model.sensor_models import AnalogSensorModel, default_load_cell

T = 1e-3


@pytest.fixture(scope="module")
def bench():
    return load_parameter_set("bench")


class Harness:
    """The test as the host: sends packets, advances the device, reads what it sends."""

    def __init__(self, params, **config) -> None:
        self.firmware = DeviceFirmware(params, DeviceConfig(**config), record=True)
        self.decoder = P.FrameDecoder(accept=P.Direction.DEVICE_TO_HOST)
        self.now = 0.0
        self.seq = 0
        self.inbox: list[P.Packet] = []

    def send(self, packet: P.Packet) -> list[P.Packet]:
        self.firmware.receive(P.encode_frame(packet), self.now)
        return self.read()

    def read(self) -> list[P.Packet]:
        packets = self.decoder.feed(self.firmware.take_output())
        self.inbox += packets
        return packets

    def start(self, watchdog_ms: int = 50) -> P.InfoPacket:
        (info,) = self.send(P.HelloPacket(P.PROTOCOL_VERSION, 1))
        (ack,) = self.send(P.ConfigurePacket(1, watchdog_ms, int(P.ConfigureFlags.STREAMING)))
        assert ack.result == P.AckResult.OK
        return info

    def command(
        self, value: float, mode: P.CommandMode = P.CommandMode.VOLTAGE, answered: int | None = None
    ) -> None:
        self.seq += 1
        sample = self.firmware.sample if answered is None else answered
        self.send(P.CommandPacket(self.seq, sample % 2**32, int(mode), value))

    def tick(self, count: int = 1) -> list[P.StatePacket]:
        """Advance ``count`` periods; the STATE packets sent."""
        states = []
        for _ in range(count):
            self.firmware.advance(self.now)
            self.now += T
            self.firmware.report_sample()
            states += [p for p in self.read() if isinstance(p, P.StatePacket)]
        return states


def test_watchdog_trips_after_its_timeout_and_stops_the_motor(bench) -> None:
    h = Harness(bench)
    h.start(watchdog_ms=50)
    h.command(10.0)
    states = h.tick(5)
    assert [s.applied_voltage for s in states] == [10.0] * 5
    assert all(s.status & P.Status.MOTOR_ENABLED for s in states)
    # No more commands: the held 10 V stays applied up to the timeout, then the stop mode.
    trip_time = None
    for _ in range(100):
        before = h.now
        (state,) = h.tick()
        if state.faults & P.Fault.WATCHDOG:
            trip_time = before
            break
        assert state.applied_voltage == 10.0
    assert trip_time is not None
    # The command came at t = 0: the first period that starts more than 50 ms later is stopped.
    assert 0.050 < trip_time <= 0.050 + T + 1e-12
    assert state.applied_voltage == 0.0 and not state.status & P.Status.MOTOR_ENABLED
    faults = [p for p in h.inbox if isinstance(p, P.FaultPacket)]
    assert len(faults) == 1 and faults[0].raised == P.Fault.WATCHDOG
    assert h.firmware.counters.watchdog_trips == 1


def test_the_stop_mode_is_zero_volts_a_dynamic_brake(bench) -> None:
    """0 V across the armature: the back-EMF drives a braking current, L·di/dt = −R·i − K_f·ω1."""
    params = bench
    h = Harness(params, watchdog_timeout=0.01)
    h.start(watchdog_ms=10)
    h.firmware.simulator.reset(tire_speed=60.0, roller_speed=20.0, current=0.5)
    h.command(8.0)
    h.tick(30)  # trips at 10 ms
    stopped = [r for r in h.firmware.records if r.faults & P.Fault.WATCHDOG]
    assert len(stopped) > 10 and all(r.applied_voltage == 0.0 for r in stopped)
    # Over one stopped period the current follows the 0 V equation's exact solution
    # (ω1 changes by < 0.1 % over a period, so K_f·ω1 is held at its mean).
    a, b = stopped[3], stopped[4]
    rate = params.armature_resistance / params.armature_inductance
    back_emf = params.back_emf_constant * 0.5 * (a.tire_speed + b.tire_speed)
    decay = math.exp(-rate * T)
    expected = a.current * decay - back_emf / params.armature_resistance * (1.0 - decay)
    assert b.current == pytest.approx(expected, rel=1e-4, abs=1e-9)
    assert abs(b.current) < abs(a.current)  # braking, not coasting (i would be 0 at once)


def test_after_a_trip_only_a_clear_and_a_fresh_command_restart_the_motor(bench) -> None:
    h = Harness(bench)
    h.start(watchdog_ms=10)
    h.command(6.0)
    h.tick(20)
    assert h.firmware.faults & P.Fault.WATCHDOG
    h.command(6.0)  # accepted, but the fault is latched
    assert h.tick(3)[-1].applied_voltage == 0.0
    (ack,) = h.send(P.ClearFaultsPacket(9, int(P.Fault.WATCHDOG)))
    assert ack.result == P.AckResult.OK and ack.sample == h.firmware.sample + 1
    state = h.tick()[0]
    assert state.faults == 0 and state.applied_voltage == 0.0  # the command held before is gone
    h.command(7.0)
    assert h.tick()[0].applied_voltage == 7.0


def test_heartbeats_do_not_feed_the_watchdog(bench) -> None:
    h = Harness(bench)
    h.start(watchdog_ms=10)
    h.command(5.0)
    for k in range(20):
        replies = h.send(P.HeartbeatPacket(k))
        assert isinstance(replies[0], P.HeartbeatReplyPacket) and replies[0].seq == k
        h.tick()
    assert h.firmware.faults & P.Fault.WATCHDOG


def test_commands_from_damaged_frames_are_never_applied(bench) -> None:
    h = Harness(bench)
    h.start(watchdog_ms=1000)
    h.command(5.0)
    assert h.tick()[0].applied_voltage == 5.0
    corruption = FrameCorruption(flip=0.3, truncate=0.3, wrong_version=0.4, seed=10)
    corrupt = StreamCorruptor(corruption)
    rejected_before = h.firmware.decoder.counters.frames_rejected
    for k in range(300):
        h.seq += 1
        frame = P.encode_frame(P.CommandPacket(h.seq, h.firmware.sample, 0, 20.0 + k * 1e-3))
        h.firmware.receive(corrupt(frame), h.now)
        state = h.tick()[0]
        assert state.applied_voltage == 5.0, k
    assert (
        h.firmware.decoder.counters.frames_rejected - rejected_before >= corruption.damaged == 300
    )
    assert h.firmware.decoder.counters.rejected["version"] == corruption.counts["wrong_version"]
    # The device reports its rejections in every STATE, and still obeys a good command.
    assert state.rx_errors == h.firmware.decoder.counters.frames_rejected % 2**16 > 0
    h.command(7.0)
    assert h.tick()[0].applied_voltage == 7.0


def test_duplicate_and_old_sequence_numbers_are_ignored(bench) -> None:
    h = Harness(bench)
    h.start()
    h.send(P.CommandPacket(10, 0, 0, 3.0))
    h.send(P.CommandPacket(10, 0, 0, 9.0))  # duplicate
    h.send(P.CommandPacket(9, 0, 0, 9.0))  # older
    assert h.tick()[0].applied_voltage == 3.0
    assert h.firmware.counters.commands_duplicate == 2
    h.send(P.HelloPacket(P.PROTOCOL_VERSION, 2))  # a new session restarts the sequence
    h.send(P.CommandPacket(1, h.firmware.sample, 0, 4.0))
    assert h.tick()[0].applied_voltage == 4.0


@pytest.mark.parametrize(
    "packet",
    [
        P.CommandPacket(1, 0, int(P.CommandMode.VOLTAGE), math.nan),
        P.CommandPacket(1, 0, int(P.CommandMode.VOLTAGE), math.inf),
        P.CommandPacket(1, 0, 7, 1.0),
    ],
    ids=["nan", "inf", "unknown-mode"],
)
def test_an_invalid_command_latches_a_fault_and_stops(bench, packet: P.CommandPacket) -> None:
    h = Harness(bench)
    h.start()
    h.send(P.CommandPacket(0, 0, 0, 5.0))
    h.send(packet)
    state = h.tick()[0]
    assert state.faults & P.Fault.COMMAND_INVALID and state.applied_voltage == 0.0
    h.command(5.0)
    assert h.tick()[0].applied_voltage == 0.0  # latched until cleared


def test_commands_are_clipped_to_the_supply_and_duty_scales_it(bench) -> None:
    h = Harness(bench)
    h.start()
    h.command(100.0)
    assert h.tick()[0].applied_voltage == bench.supply_voltage
    h.command(-0.25, P.CommandMode.DUTY)
    assert h.tick()[0].applied_voltage == pytest.approx(-0.25 * bench.supply_voltage)
    h.command(-3.0, P.CommandMode.DUTY)
    assert h.tick()[0].applied_voltage == -bench.supply_voltage


def test_set_state_takes_effect_at_the_acknowledged_sample(bench) -> None:
    h = Harness(bench)
    h.start()
    h.tick(3)
    (ack,) = h.send(
        P.SetStatePacket(5, 50.0, 16.0, 0.4, int(P.SetStateFlags.FRICTION_AT_STEADY_STATE))
    )
    assert ack.result == P.AckResult.OK
    (state,) = h.tick()
    assert state.sample == ack.sample
    record = h.firmware.records[-1]
    assert (record.tire_speed, record.roller_speed, record.current) == (50.0, 16.0, 0.4)
    # Steady friction: μ is the map's steady state at that slip (no transient), up to the
    # distributed model's first-order discretisation error (≈ 0.3 % at N = 50, docs/model.md §3).
    model = h.firmware.simulator.friction_model
    slip = bench.roller_radius * 16.0 - bench.tire_radius * 50.0
    assert record.friction_coefficient == pytest.approx(
        float(model.steady_map(slip, 16.0)), rel=5e-3
    )


def test_set_state_is_refused_by_firmware_that_cannot_and_checked_when_it_can(bench) -> None:
    real = Harness(bench, supports_set_state=False)
    real.start()
    (ack,) = real.send(P.SetStatePacket(5, 50.0, 16.0, 0.4, 1))
    assert ack.result == P.AckResult.UNSUPPORTED
    assert not real.firmware.capabilities & P.Capability.SET_STATE
    sim = Harness(bench)
    sim.start()
    (ack,) = sim.send(P.SetStatePacket(5, math.nan, 16.0, 0.4, 1))
    assert ack.result == P.AckResult.INVALID_ARGUMENT


def test_configure_checks_the_watchdog_range_and_streaming_can_be_turned_off(bench) -> None:
    h = Harness(bench)
    h.start()
    (ack,) = h.send(P.ConfigurePacket(2, 2, int(P.ConfigureFlags.STREAMING)))
    assert ack.result == P.AckResult.INVALID_ARGUMENT
    assert h.firmware.watchdog_timeout == 0.05
    (ack,) = h.send(P.ConfigurePacket(3, 200, 0))
    assert ack.result == P.AckResult.OK and h.firmware.watchdog_timeout == pytest.approx(0.2)
    assert h.tick(3) == []


def test_hardware_over_current_latches(bench) -> None:
    h = Harness(bench, over_current_trip=0.3)
    h.start()
    h.command(24.0)
    states = h.tick(40)
    tripped = [s for s in states if s.faults & P.Fault.OVER_CURRENT]
    assert tripped and all(s.applied_voltage == 0.0 for s in tripped[1:])
    assert h.firmware.counters.over_current_trips == 1


def test_torque_sensor_reads_the_shaft_torque_of_the_model(bench) -> None:
    """T_s = I1·dω1/dt − μ·F_n·R1, checked with dω1/dt from central differences of the truth.

    Also the motor side of the same shaft: T_s = K_m·i − B·ω1 − J_m·dω1/dt.
    """
    sensor = AnalogSensorModel(LinearCalibration(1e-6, 0.0), 0.0, -(1 << 23), (1 << 23) - 1)
    h = Harness(bench, torque_sensor=sensor, load_cell=default_load_cell(noise=0.0))
    h.start(watchdog_ms=1000)
    h.firmware.simulator.reset(tire_speed=40.0, roller_speed=13.0, current=0.2)
    h.command(12.0)
    states = h.tick(60)
    records = list(h.firmware.records)[-len(states) :]
    p = bench
    for k in range(20, 59):
        acceleration = (records[k + 1].tire_speed - records[k - 1].tire_speed) / (2 * T)
        tire_side = (
            p.tire_inertia * acceleration
            - records[k].friction_coefficient * p.normal_load * p.tire_radius
        )
        motor_side = (
            p.torque_constant * records[k].current
            - p.tire_viscous_friction * records[k].tire_speed
            - p.motor_inertia * acceleration
        )
        reading = states[k].torque_raw * 1e-6
        assert reading == pytest.approx(tire_side, abs=2e-5)
        assert reading == pytest.approx(motor_side, abs=2e-5)
        assert states[k].status & P.Status.TORQUE_VALID and states[k].status & P.Status.LOAD_VALID
        assert states[k].normal_load_raw * 1e-3 == pytest.approx(p.normal_load, abs=1e-3)


def test_encoder_counts_follow_the_integrated_speed(bench) -> None:
    h = Harness(bench)
    h.start()
    h.firmware.simulator.reset(tire_speed=50.0, roller_speed=17.0, current=0.0)
    h.command(10.0)
    states = h.tick(500)
    records = list(h.firmware.records)[-500:]
    speeds = np.array([r.tire_speed for r in records])
    angle = np.trapezoid(speeds, dx=T)  # the truth between the first and last sample
    counts = P.counter_delta(states[-1].tire_count, states[0].tire_count)
    assert counts == pytest.approx(angle * 4096 / (2 * math.pi), abs=1.5)


def test_host_pacing_waits_for_the_answer_then_for_the_watchdog(bench) -> None:
    h = Harness(bench, pacing="host")
    h.start(watchdog_ms=100)
    assert not h.firmware.awaiting_host(h.now)  # no host command yet: runs in real time
    h.command(3.0)
    assert h.firmware.answer_ready  # it answered the current sample
    h.tick()
    assert h.firmware.awaiting_host(h.now) and not h.firmware.answer_ready
    h.command(3.0, answered=h.firmware.sample - 1)  # an answer to an older sample does not pace
    assert not h.firmware.answer_ready
    assert not h.firmware.awaiting_host(h.now + 0.2)  # the watchdog bounds the wait
    (ack,) = h.send(P.SetStatePacket(8, 20.0, 7.0, 0.0, 1))
    assert h.firmware.answer_ready  # a SET_STATE runs at once ...
    h.tick()
    assert h.firmware.holding and h.firmware.awaiting_host(
        h.now + 100.0
    )  # ... then holds, no timeout
    h.command(1.0)
    assert not h.firmware.holding and h.firmware.answer_ready


def test_device_config_rejects_bad_values() -> None:
    with pytest.raises(ValueError, match="watchdog_timeout must be in"):
        DeviceConfig(watchdog_timeout=0.001)
    with pytest.raises(ValueError, match="pacing 'fast' is not one of"):
        DeviceConfig(pacing="fast")
    with pytest.raises(ValueError, match="control_period"):
        DeviceConfig(control_period=1.0)
