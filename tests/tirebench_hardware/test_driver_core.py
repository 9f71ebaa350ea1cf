"""The driver's logic against the firmware model over an in-memory line (no ROS, simulated time).

Everything the driver node does except ROS: sample → PlantSample, the safety
rules on commands, timeouts, reset and reconnect semantics, μ, and damaged
frames.  The node tests (test_driver_node.py) repeat the essentials through
a real pty and ROS.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tirebench_hardware import protocol as P
from tirebench_hardware.device_firmware import DeviceConfig
from tirebench_hardware.driver_core import DeviceMismatch, DriverSettings, FrictionSource
from tirebench_hardware.fault_injection import FrameCorruption
from tirebench_hardware.loopback import LoopbackBench
from tirebench_model.parameters import load_parameter_set
from tirebench_model.simulator import BenchSimulator
from tirebench_model.velocity_estimator import (
    make_velocity_estimator,
    quantisation_angle_noise,
)

T = 1e-3


@pytest.fixture(scope="module")
def bench():
    return load_parameter_set("bench")


def started(
    params,
    *,
    device: DeviceConfig | None = None,
    settings: DriverSettings | None = None,
    state=(60.0, 20.0, 0.3),
    **kwargs,
) -> LoopbackBench:
    """Connected, reset to ``state`` (ω1, ω2, i) at step 0; the first sample published."""
    hil = LoopbackBench(params, device or DeviceConfig(pacing="host"), settings, **kwargs)
    hil.connect()
    ok, message = hil.reset(*state)
    assert ok, message
    assert hil.advance(), "the reset sample was not published"
    return hil


def run(hil: LoopbackBench, voltage: float, steps: int) -> None:
    """Answer each published sample with ``voltage`` for ``steps`` periods."""
    for _ in range(steps):
        sample = hil.samples[-1]
        hil.command(sample.step, voltage)
        hil.advance()


def test_the_reset_sample_is_step_zero_at_the_requested_state(bench) -> None:
    hil = started(bench, state=(60.0, 20.0, 0.3))
    first = hil.samples[0]
    record = hil.firmware.records[-1]
    assert (first.step, first.time) == (0, 0.0)
    assert (record.tire_speed, record.roller_speed, record.current) == (60.0, 20.0, 0.3)
    assert first.tire_speed == pytest.approx(
        60.0, abs=1e-9
    ) and first.roller_speed == pytest.approx(20.0, abs=1e-9)
    assert first.current == pytest.approx(0.3, abs=0.03)  # 5 mA noise, 2.4 mA steps
    assert (
        first.friction_source is FrictionSource.ESTIMATED and first.normal_load == bench.normal_load
    )
    assert (
        "state set by the device simulator"
        in hil.core.reset(
            tire_speed=1, roller_speed=1, current=0, steady=True, step=5, time_=0.0, timeout=0
        )[1]
    )


def test_published_speeds_and_current_track_the_truth_within_the_computed_noise(bench) -> None:
    hil = started(bench)
    run(hil, 10.0, 1500)
    truth = list(hil.firmware.records)[-1000:]
    samples = hil.samples[-1000:]
    assert [s.sample for s in samples] == [r.sample for r in truth]
    estimator = make_velocity_estimator("kalman", 4096, T, bandwidth=150.0)
    sigma = estimator.noise_gain * quantisation_angle_noise(4096)
    tire_error = np.array(
        [s.tire_speed - r.tire_speed for s, r in zip(samples, truth, strict=True)]
    )
    roller_error = np.array(
        [s.roller_speed - r.roller_speed for s, r in zip(samples, truth, strict=True)]
    )
    current_error = np.array([s.current - r.current for s, r in zip(samples, truth, strict=True)])
    # White-noise prediction, with room for the steady-speed departure documented in §7.
    assert np.sqrt(np.mean(tire_error**2)) < 2.6 * sigma
    assert np.sqrt(np.mean(roller_error**2)) < 2.6 * sigma
    assert abs(np.mean(tire_error)) < sigma and abs(np.mean(roller_error)) < sigma
    # Current: 5 mA sensor noise and one 2.44 mA count of rounding.
    expected_current = math.hypot(0.005, 10 / 4096 / math.sqrt(12))
    assert np.sqrt(np.mean(current_error**2)) == pytest.approx(expected_current, rel=0.15)
    # Steps and times are the plant's: one per period.
    assert [s.step for s in samples] == list(range(samples[0].step, samples[0].step + 1000))
    assert samples[-1].time == pytest.approx(samples[-1].step * T)


def test_commands_pass_through_the_plant_safety_rules(bench) -> None:
    hil = started(bench)
    hil.command(0, 30.0)  # beyond V_s: clipped, counted
    hil.advance()
    hil.command(1, math.nan)  # not finite: refused, 0 V
    hil.advance()
    hil.command(2, -5.0)
    hil.advance()
    s1, s2, s3 = hil.samples[1:4]
    assert s1.applied_voltage == bench.supply_voltage and s1.status.voltage_clipped
    assert s1.status.commanded_voltage == bench.supply_voltage and s1.counters.clipped_commands == 1
    assert (
        s2.applied_voltage == 0.0
        and s2.status.command_rejected
        and s2.counters.rejected_commands == 1
    )
    assert s3.applied_voltage == -5.0 and not (
        s3.status.voltage_clipped or s3.status.command_rejected
    )
    # The firmware never saw a non-finite value: the driver sent the supervisor's 0 V.
    assert all(math.isfinite(c.value) for c in hil.firmware.accepted_commands)
    assert hil.firmware.counters.commands_invalid == 0


def test_no_command_within_the_timeout_is_answered_with_zero_volts(bench) -> None:
    hil = started(bench, settings=DriverSettings(command_timeout=0.2))
    # Host-paced device after a reset: the first command is awaited without timeout.
    hil.now += 5.0
    hil.core.poll(hil.now)
    assert (
        hil.core.counters.commands_forwarded == 0
        and hil.core.supervisor.counters.timed_out_steps == 0
    )
    run(hil, 4.0, 3)
    hil.now += 0.25  # the controller is silent for longer than the timeout
    hil.core.poll(hil.now)
    hil.advance()
    late = hil.samples[-1]
    assert (
        late.applied_voltage == 0.0 and late.command_timeout and late.counters.timed_out_steps == 1
    )


def test_a_real_time_device_gets_zero_volts_every_sample_once_commands_are_stale(bench) -> None:
    hil = started(bench, device=DeviceConfig(pacing="realtime"))
    assert hil.core.supervisor.limits.command_timeout == pytest.approx(5 * T)
    run(hil, 4.0, 3)
    for _ in range(20):
        hil.advance()
    timed_out = [s for s in hil.samples if s.command_timeout]
    assert len(timed_out) >= 14 and all(s.applied_voltage == 0.0 for s in timed_out[1:])
    # Counted per sample without a fresh command: those flagged, and the reset sample itself,
    # whose 0 V was superseded by the first command within its period (as the plant counts).
    assert hil.samples[-1].counters.timed_out_steps == len(timed_out) + 1
    assert not hil.firmware.faults  # the driver's own zeros keep the device watchdog fed


def test_emergency_stop_reaches_the_device_at_once_and_latches(bench) -> None:
    hil = started(bench)
    run(hil, 6.0, 5)
    hil.core.set_emergency_stop(True)
    assert hil.firmware.held.value == 0.0  # sent without waiting for the next sample
    run(hil, 6.0, 5)
    assert all(s.applied_voltage == 0.0 and s.emergency_stop_latched for s in hil.samples[-5:])
    assert hil.samples[-1].status.commanded_voltage == 6.0
    hil.core.set_emergency_stop(False)
    run(hil, 6.0, 2)
    assert hil.samples[-1].applied_voltage == 6.0


def test_over_current_trips_on_the_measured_current_until_reset(bench) -> None:
    hil = started(bench, settings=DriverSettings(over_current_limit=0.5), state=(0.0, 0.0, 0.0))
    run(hil, 24.0, 30)
    tripped = [s for s in hil.samples if s.over_current_tripped]
    assert tripped and all(s.applied_voltage == 0.0 for s in tripped[2:])
    ok, _ = hil.reset(0.0, 0.0, 0.0)
    assert ok
    hil.advance()
    assert not hil.samples[-1].over_current_tripped and hil.samples[-1].step == 0


def test_over_speed_trips_on_the_estimated_speeds(bench) -> None:
    hil = started(bench, settings=DriverSettings(tire_speed_limit=61.0), state=(60.0, 20.0, 0.3))
    run(hil, 24.0, 200)  # accelerates the tire past 61 rad/s
    tripped = [s for s in hil.samples if s.over_speed_tripped]
    assert (
        tripped and tripped[0].tire_speed > 61.0
    )  # the first sample whose estimate exceeds the limit
    assert all(s.applied_voltage == 0.0 for s in tripped[2:])
    assert "over-speed" in hil.core.supervisor.trip_reason


def test_commands_for_unpublished_old_or_answered_steps_are_ignored_and_counted(bench) -> None:
    hil = started(bench)
    run(hil, 2.0, 3)
    last = hil.samples[-1].step
    c = hil.core.counters
    assert not hil.command(last + 1, 9.0) and c.unexpected_commands == 1
    assert hil.command(last, 3.0)
    assert not hil.command(last, 9.0) and not hil.command(last - 1, 9.0) and c.stale_commands == 2
    # After a new reset, answers to the old run are stale.
    hil.reset(60.0, 20.0, 0.3, step=100)
    hil.advance()
    assert hil.samples[-1].step == 100
    assert not hil.command(last, 9.0) and c.stale_commands == 3
    assert hil.firmware.held is None or hil.firmware.held.value != 9.0


def test_reconnect_keeps_counting_steps_and_applies_zero_until_commanded_afresh(bench) -> None:
    hil = started(bench, settings=DriverSettings(command_timeout=0.02))  # device watchdog 50 ms
    run(hil, 6.0, 20)
    before = hil.samples[-1]
    hil.disconnect()
    for _ in range(50):  # the bench runs on while unplugged; its watchdog trips
        hil.firmware.advance(hil.now)
        hil.now += T
    assert hil.firmware.faults & P.Fault.WATCHDOG
    hil.connect()  # clears WATCHDOG during the handshake, as the link thread does
    assert not hil.firmware.faults
    for _ in range(hil.core.warmup_samples + 5):
        hil.advance()
    resumed = [s for s in hil.samples if s.step > before.step]
    assert resumed, "no sample after the reconnect"
    first = resumed[0]
    # Same device boot: the step is the device's sample count since the reset.
    assert first.step == first.sample - hil.samples[0].sample
    assert hil.core.counters.warmup_samples == hil.core.warmup_samples
    assert all(s.applied_voltage == 0.0 for s in resumed)
    # A late answer to a step from before the disconnect is not a fresh command.
    assert not hil.command(before.step, 6.0)
    assert hil.command(resumed[-1].step, 6.0)
    hil.advance()
    assert hil.samples[-1].applied_voltage == 6.0


def test_autostart_publishes_step_zero_once_the_estimators_have_settled(bench) -> None:
    hil = LoopbackBench(bench, DeviceConfig(), DriverSettings(autostart=True))
    hil.firmware.simulator.reset(tire_speed=30.0, roller_speed=10.0, current=0.0)
    hil.connect()
    for _ in range(hil.core.warmup_samples + 20):
        hil.advance()
    first = hil.samples[0]
    assert (first.step, first.time) == (0, 0.0)
    assert first.sample - hil.samples[0].sample == 0 and len(hil.samples) == 21
    truth = {r.sample: r for r in hil.firmware.records}[first.sample]
    assert first.tire_speed == pytest.approx(truth.tire_speed, abs=0.2)
    assert first.roller_speed == pytest.approx(truth.roller_speed, abs=0.2)


def test_hardware_without_set_state_resets_only_where_it_is(bench) -> None:
    hil = LoopbackBench(bench, DeviceConfig(supports_set_state=False))
    hil.connect()
    for _ in range(5):
        hil.advance()
    ok, message = hil.reset(60.0, 20.0, 0.3)
    assert (
        not ok
        and "cannot be set to a state" in message
        and "bring the bench there first" in message
    )
    ok, message = hil.reset(0.1, 0.0, 0.0)
    assert ok and "state as measured" in message
    hil.advance()
    assert hil.samples[-1].step == 0


def _cruise(params, device: DeviceConfig, steps: int) -> LoopbackBench:
    """Steady rolling at 8 m/s with the cruise's feedforward voltage held (docs/model.md §4
    start).
    """
    roller_speed = 8.0 / params.roller_radius
    # The cruise state from the plant model itself: settle a simulator at the feedforward voltage.
    sim = BenchSimulator(params)
    sim.reset(tire_speed=(8.0 + 0.21) / params.tire_radius, roller_speed=roller_speed, current=0.75)
    hil = started(params, device=device, state=(sim.tire_speed, sim.roller_speed, sim.current))
    run(hil, 7.2, steps)
    return hil


def test_friction_is_estimated_from_the_roller_without_sensors(bench) -> None:
    hil = _cruise(bench, DeviceConfig(pacing="host"), 1500)
    samples, truth = hil.samples[-800:], list(hil.firmware.records)[-800:]
    assert all(s.friction_source is FrictionSource.ESTIMATED for s in samples)
    error = np.array(
        [
            s.friction_coefficient - r.friction_coefficient
            for s, r in zip(samples, truth, strict=True)
        ]
    )
    mu = np.array([r.friction_coefficient for r in truth])
    assert np.mean(np.abs(mu)) > 0.05  # a real traction demand
    assert np.sqrt(np.mean(error**2)) < 0.01


def test_friction_is_measured_with_torque_sensor_and_load_cell(bench) -> None:
    hil = _cruise(
        bench, DeviceConfig.with_sensors(load_cell=True, torque_sensor=True, pacing="host"), 1500
    )
    samples, truth = hil.samples[-800:], list(hil.firmware.records)[-800:]
    assert all(s.friction_source is FrictionSource.MEASURED for s in samples)
    error = np.array(
        [
            s.friction_coefficient - r.friction_coefficient
            for s, r in zip(samples, truth, strict=True)
        ]
    )
    assert np.sqrt(np.mean(error**2)) < 0.005
    assert np.mean([s.normal_load for s in samples]) == pytest.approx(bench.normal_load, abs=0.05)


def test_damaged_frames_never_become_samples_and_never_apply_a_command(bench) -> None:
    corruption = FrameCorruption(flip=0.1, truncate=0.1, garbage=0.1, wrong_version=0.1, seed=11)
    inbound = FrameCorruption(flip=0.1, truncate=0.1, garbage=0.1, wrong_version=0.1, seed=12)
    hil = LoopbackBench(
        bench,
        DeviceConfig(pacing="host"),
        DriverSettings(command_timeout=0.2),
        corrupt_output=corruption,
        corrupt_input=inbound,
    )
    hil.connect()  # the handshake is not damaged: the injectors count the run's frames
    ok = False
    while not ok:  # the reset's own frames may be damaged: retry, as an operator would
        ok, _ = hil.reset(60.0, 20.0, 0.3)
    sent_voltages = {0.0}
    intact_samples = set()
    for k in range(2000):
        published = hil.advance()
        if corruption.intact:
            intact_samples.add(hil.firmware.sample)
        for sample in published:
            voltage = 1.0 + (k % 97) * 0.05
            sent_voltages.add(float(np.float32(voltage)))
            hil.command(sample.step, voltage)
        if not published:
            hil.now += 0.25  # the controller waits in vain; the driver times out with 0 V
            hil.core.poll(hil.now)
    published = {s.sample for s in hil.samples}
    assert published <= intact_samples | {hil.samples[0].sample}
    assert len(published) > 0.6 * 2000
    decoder = hil.decoder.counters
    assert decoder.rejected["version"] == corruption.counts["wrong_version"] > 0
    assert decoder.frames_rejected >= corruption.damaged
    ordered = sorted(published)
    assert hil.core.counters.lost_samples == ordered[-1] - ordered[0] + 1 - len(published)
    # Every voltage the device applied came from an intact command (or is the stop's 0 V).
    applied = {r.applied_voltage for r in hil.firmware.records}
    assert applied <= sent_voltages
    assert hil.firmware.decoder.counters.rejected["version"] == inbound.counts["wrong_version"] > 0


def test_an_unanswered_first_sample_is_published_again_when_the_device_repeats_it(bench) -> None:
    hil = started(bench)  # host-paced: the device holds the reset sample until answered
    first = hil.samples[0]
    hil.now += 0.5
    assert hil.report() == []  # the device's repeat, too early: dropped
    hil.now += 0.6
    (again,) = hil.report()
    assert again == first and hil.core.counters.republished_samples == 1
    hil.command(first.step, 2.0)
    hil.now += 1.5
    assert hil.report() == []  # answered: repeats are just duplicates now


def test_a_crc_valid_but_impossible_sample_is_dropped(bench) -> None:
    hil = started(bench)
    last = hil.samples[-1]
    good = hil.firmware.state_packet()
    jump = P.StatePacket(
        **{
            **good.__dict__,
            "sample": (last.sample + 1) % 2**32,
            "tire_count": (good.tire_count + 2**30) % 2**32,
        }
    )
    assert hil.core.on_packet(jump, hil.now) is None and hil.core.counters.implausible_samples == 1
    old = P.StatePacket(**{**good.__dict__, "sample": (last.sample - 3) % 2**32})
    assert hil.core.on_packet(old, hil.now) is None and hil.core.counters.out_of_order_samples == 1


def test_the_device_must_have_the_configured_encoders(bench) -> None:
    hil = LoopbackBench(bench, DeviceConfig(), DriverSettings(tire_counts_per_revolution=1024))
    with pytest.raises(
        DeviceMismatch, match="'tire_counts_per_revolution' is 1024 but the device reports 4096"
    ):
        hil.connect()


@pytest.mark.parametrize(
    "values, match",
    [
        ({"command_timeout": -1.0}, "command_timeout"),
        ({"velocity_estimator": "median"}, "velocity_estimator"),
        ({"command_timeout": 0.5, "device_watchdog_timeout": 0.1}, "must exceed"),
        ({"difference_window": 0}, "difference_window"),
    ],
)
def test_bad_driver_settings_name_the_parameter_and_the_allowed_values(values, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        DriverSettings(**values)


def within_two_percent_or_flagged(hil: LoopbackBench, samples) -> list:
    """The samples flagged as re-initialising; every other one within 2 % of the device's truth."""
    truth = {r.sample: r for r in hil.firmware.records}
    flagged = []
    for sample in samples:
        if sample.speed_estimate_reinitialising:
            flagged.append(sample)
            continue
        record = truth[sample.sample]
        assert sample.tire_speed == pytest.approx(record.tire_speed, rel=0.02), sample.step
        assert sample.roller_speed == pytest.approx(record.roller_speed, rel=0.02), sample.step
    return flagged


def test_an_encoder_offset_is_rejected_then_re_referenced_and_flagged_not_published_as_motion(
    bench,
) -> None:
    hil = started(bench, device=DeviceConfig())
    events = hil.events
    events.clear()  # the events from here on
    run(hil, 3.0, 200)
    before = len(hil.samples)
    hil.firmware.inject_encoder_offset(tire=10**6)
    run(hil, 3.0, 300)
    c = hil.core.counters
    assert (c.implausible_samples, c.encoder_rereferences, c.estimator_restarts) == (2, 1, 0)
    flagged = within_two_percent_or_flagged(hil, hil.samples[before:])
    assert len(flagged) == c.reinitialising_samples == hil.core.warmup_samples
    assert [kind for kind, _ in events] == ["implausible", "implausible"]
    assert "rejected" in events[0][1] and "encoder reference jumped (tire by +" in events[1][1]
    # Re-referenced within the quantisation of the rate it continues (module docstring).
    assert abs(hil.core.estimation.plausibility.offsets[0] - 10**6) <= 2
    # The two rejected samples are missing (lost), the rest in order.
    steps = [s.step for s in hil.samples[before - 1 :]]
    assert steps == sorted(steps) and steps[-1] - steps[0] == len(steps) - 1 + 2


def test_a_stall_restarts_the_estimators_and_flags_instead_of_publishing_a_transient(
    bench,
) -> None:
    # The device's watchdog outlasts the stall (it would stop the motor: another test's topic).
    settings = DriverSettings(command_timeout=0.5, device_watchdog_timeout=3.0)
    hil = started(bench, device=DeviceConfig(), settings=settings)
    events = hil.events
    events.clear()  # the events from here on
    run(hil, 3.0, 200)
    before = len(hil.samples)
    hil.firmware.stall_reports(0.9)
    for _ in range(900):  # the device runs on, holding the last command, sending nothing
        assert hil.advance() == []
    run(hil, 3.0, 300)
    c = hil.core.counters
    assert (c.estimator_restarts, c.encoder_rereferences, c.implausible_samples) == (1, 0, 0)
    assert c.lost_samples >= 899
    flagged = within_two_percent_or_flagged(hil, hil.samples[before:])
    assert len(flagged) == hil.core.warmup_samples and flagged[0] is hil.samples[before]
    implausible = [message for kind, message in events if kind == "implausible"]
    assert len(implausible) == 1 and "periods since the last accepted sample" in implausible[0]


def test_a_device_streaming_ten_times_faster_than_declared_is_flagged_and_counted(bench) -> None:
    hil = started(bench, device=DeviceConfig())
    events = hil.events
    events.clear()  # the events from here on
    run(hil, 3.0, 1200)
    assert not any(s.sample_rate_implausible for s in hil.samples)
    for _ in range(3500):  # ten samples per declared period of host time
        hil.command(hil.samples[-1].step, 3.0)
        hil.firmware.advance(hil.now)
        hil.now += T / 10
        hil.core.poll(hil.now)
        hil.report()
    assert hil.samples[-1].sample_rate_implausible
    assert hil.core.counters.sample_rate_faults == 1
    # The first window that ends after the change: 0.2 s as declared, 0.3 s at 10x: 6.4x.
    assert [kind for kind, _ in events] == ["implausible"] and "6.4 x faster" in events[0][1]


def test_stop_motor_sends_0_v_at_once_until_a_fresh_command(bench) -> None:
    """What the driver does on a real-time demotion (realtime.on_demoted) and on exit."""
    hil = started(bench, device=DeviceConfig())
    run(hil, 3.0, 20)
    assert hil.firmware.held is not None and hil.firmware.held.value == pytest.approx(3.0)
    hil.core.stop_motor()
    hil.pump()
    assert hil.firmware.held.value == 0.0  # the device holds 0 V from now on
    hil.advance()
    hil.advance()
    assert hil.firmware.records[-1].applied_voltage == 0.0
    run(hil, 3.0, 3)  # a fresh command answers a sample published after the stop
    assert hil.firmware.held.value == pytest.approx(3.0)
