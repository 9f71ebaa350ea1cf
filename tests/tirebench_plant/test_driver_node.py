"""The driver node against the device simulator through a pseudo-terminal, over ROS.

Each test runs the simulator in this process (so the test can read the
device's truth, unplug it, corrupt its line) and the driver as its own
process on this session's isolated graph; the test itself answers
``PlantState`` with ``MotorCommand``\\ s where a controller would.
"""

from __future__ import annotations

import math
import signal
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from tirebench_hardware import protocol as P
from tirebench_hardware.device_firmware import DeviceConfig
from tirebench_hardware.fault_injection import FrameCorruption
from tirebench_model.parameters import load_parameter_set
from tirebench_msgs.msg import MotorCommand, PlantState
from tirebench_msgs.srv import ResetBench, SetEmergencyStop
from tirebench_node import topics
from tirebench_plant.device_simulator import DeviceSimulator

NS = "/" + topics.NAMESPACE + "/"
PERIOD = 5e-3  # real-time device tests run at 200 Hz: robust on a loaded 2-core machine
# Generous timeouts where the test is not about them: a loaded machine may stall a process for
# a few hundred milliseconds, which must not trip the device's watchdog.
TIMEOUTS = ("command_timeout:=0.5", "device_watchdog_timeout:=3.0")


@pytest.fixture(scope="module")
def bench():
    return load_parameter_set("bench")


class Bench:
    """The test's side of the graph: PlantState in, MotorCommand out, services, diagnostics."""

    def __init__(self, graph, answer: Callable[[PlantState], float | None] | None = None) -> None:
        self.graph = graph
        self.node = graph.node
        self.states: list[PlantState] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.answer = answer
        self.commands = self.node.create_publisher(
            MotorCommand, NS + topics.MOTOR_COMMAND, topics.BENCH_QOS
        )
        self.node.create_subscription(
            PlantState, NS + topics.PLANT_STATE, self._on_state, topics.BENCH_QOS
        )
        self.node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS, self.diagnostics.append, topics.DIAGNOSTICS_QOS
        )

    def _on_state(self, state: PlantState) -> None:
        self.states.append(state)
        voltage = self.answer(state) if self.answer is not None else None
        if voltage is not None:
            self.command(state.step, voltage)

    def command(self, step: int, voltage: float) -> None:
        """Answer the state of ``step``, echoing its run and token (the plant's admission)."""
        state = next((s for s in reversed(self.states) if s.step == step), None)
        message = MotorCommand(step=step, voltage=voltage)
        if state is not None:
            message.run_id, message.sample_token = state.run_id, state.sample_token
        message.header.stamp = self.states[-1].header.stamp if self.states else message.header.stamp
        self.commands.publish(message)

    def wait_ready(self, process) -> None:
        ok = self.graph.wait_for_endpoints(NS + topics.PLANT_STATE, publishers=1, timeout=30.0)
        assert ok and process.is_running(), process.log_text()[-3000:]
        assert self.graph.wait_for_endpoints(NS + topics.MOTOR_COMMAND, subscribers=1, timeout=10.0)

    def call(self, service_type, name: str, request, timeout: float = 10.0):
        return self.graph.call_service(service_type, NS + name, request, timeout)

    def reset(
        self,
        tire_speed: float = 60.0,
        roller_speed: float = 20.0,
        current: float = 0.3,
        step: int = 0,
    ):
        # The device must be connected: the driver connects within its reconnect interval.
        deadline = time.monotonic() + 15.0
        while True:
            response = self.call(
                ResetBench,
                topics.RESET_SERVICE,
                ResetBench.Request(
                    tire_speed=tire_speed,
                    roller_speed=roller_speed,
                    current=current,
                    friction_at_steady_state=True,
                    step=step,
                    time=step * PERIOD,
                ),
            )
            if response.success or time.monotonic() > deadline:
                return response
            self.graph.spin(0.2)

    def status(self, name: str) -> DiagnosticStatus | None:
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == name:
                    return status
        return None

    def wait_status(
        self, name: str, predicate: Callable[[DiagnosticStatus], bool], timeout: float
    ) -> DiagnosticStatus:
        found: list[DiagnosticStatus] = []

        def check() -> bool:
            status = self.status(name)
            if status is not None and predicate(status):
                found.append(status)
                return True
            return False

        assert self.graph.wait_for(check, timeout), (
            f"no matching {name!r} diagnostic; last: {self.status(name)}"
        )
        return found[0]


def values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def device_truth(simulator: DeviceSimulator) -> dict[int, object]:
    return {r.sample: r for r in simulator.call(lambda fw: list(fw.records))}


def test_driver_publishes_plant_state_applies_commands_and_obeys_the_emergency_stop(
    bench, start_driver, graph, tmp_path: Path
) -> None:
    link = tmp_path / "device"
    simulator = DeviceSimulator(
        bench, DeviceConfig(control_period=PERIOD), link_path=link, record=True
    )
    with simulator:
        driver = start_driver(link, *TIMEOUTS)
        side = Bench(graph, answer=lambda state: 3.0)
        side.wait_ready(driver)
        response = side.reset()
        assert response.success, response.message
        assert graph.wait_for(lambda: len(side.states) >= 150, 20.0), driver.log_text()[-3000:]
        plant = side.wait_status("tirebench: plant", lambda s: s.message == "running", 5.0)
        link_status = side.wait_status("tirebench: device link", lambda s: True, 5.0)
        # The host's serial path is timed (issue 18): once samples and commands went through,
        # each part has its percentiles (NaN = nothing timed yet).
        timed = ("serial_write", "frame_decode", "sample_estimate", "state_publish")
        timing = values(
            side.wait_status(
                "tirebench: device link",
                lambda s: all(values(s).get(f"{n}_p50_us", "nan") != "nan" for n in timed),
                5.0,
            )
        )
        for name in timed:
            p50, p99 = float(timing[f"{name}_p50_us"]), float(timing[f"{name}_p99_us"])
            assert 0.0 < p50 <= p99, (name, p50, p99)
        truth = device_truth(simulator)
        states = list(side.states)
        # The e-stop: 0 V at once and on every sample while latched, whatever is commanded.
        response = side.call(
            SetEmergencyStop, topics.EMERGENCY_STOP_SERVICE, SetEmergencyStop.Request(engage=True)
        )
        assert response.success and response.latched
        assert graph.wait_for(
            lambda: (
                side.states[-1].emergency_stop_latched and side.states[-1].applied_voltage == 0.0
            ),
            5.0,
        )
        count = len(side.states)
        assert graph.wait_for(lambda: len(side.states) > count + 40, 10.0)
        assert all(
            s.applied_voltage == 0.0 and s.commanded_voltage == 3.0
            for s in side.states[count + 2 :]
        )
        estop = side.wait_status("tirebench: plant", lambda s: "e-stop" in s.message, 5.0)
        side.call(
            SetEmergencyStop, topics.EMERGENCY_STOP_SERVICE, SetEmergencyStop.Request(engage=False)
        )
        assert graph.wait_for(lambda: side.states[-1].applied_voltage == 3.0, 5.0), (
            side.states[-1],
            simulator.call(lambda fw: (fw.faults, fw.held)),
            side.status("tirebench: device link"),
        )
        # An orderly stop of the driver leaves the device at 0 V, not at its last command.
        assert simulator.call(lambda fw: fw.held.value) == 3.0
        assert driver.stop() == 0
        records = simulator.call(lambda fw: list(fw.records))
        assert simulator.call(lambda fw: fw.held.value) == 0.0
        last_driven = max(i for i, r in enumerate(records) if r.applied_voltage == 3.0)
        # 0 V by command right after the last 3 V period, before any watchdog trip (which
        # follows later, the driver being gone).
        assert (
            records[last_driven + 2].applied_voltage == 0.0 and not records[last_driven + 2].faults
        )
    assert estop.level == DiagnosticStatus.WARN
    steps = [s.step for s in states]
    assert steps[0] == 0 and steps == list(range(len(steps)))  # every sample, in order, none lost
    assert [round(s.header.stamp.sec + s.header.stamp.nanosec * 1e-9, 6) for s in states[:5]] == [
        round(k * PERIOD, 6) for k in range(5)
    ]
    reset_sample = next(
        r.sample for r in truth.values() if r.tire_speed == 60.0 and r.roller_speed == 20.0
    )
    for state in states[10:]:
        record = truth[reset_sample + state.step]
        assert state.tire_speed == pytest.approx(record.tire_speed, abs=0.5)
        assert state.roller_speed == pytest.approx(record.roller_speed, abs=0.5)
        assert state.current == pytest.approx(record.current, abs=0.05)
        assert state.applied_voltage == record.applied_voltage
        assert state.slip_velocity == pytest.approx(
            bench.roller_radius * state.roller_speed - bench.tire_radius * state.tire_speed
        )
        assert state.friction_source == PlantState.FRICTION_ESTIMATED
    # The driver answers each sample; in real time the device applies it from the next period.
    applied = [truth[reset_sample + s.step].applied_voltage for s in states[20:]]
    assert applied.count(3.0) > 0.9 * len(applied)
    assert (
        values(plant)["mode"] == "hardware" and values(plant)["motor_energy_conserving"] == "False"
    )
    assert (
        link_status.level == DiagnosticStatus.OK and values(link_status)["frames_rejected"] == "0"
    )


class RecordingCorruption(FrameCorruption):
    """Remembers which STATE samples left the device intact."""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.intact_samples: set[int] = set()

    def corrupt(self, frame: bytes) -> bytes:
        out = super().corrupt(frame)
        if self.intact:
            packet = P.decode_frame(frame[:-1])
            if isinstance(packet, P.StatePacket):
                self.intact_samples.add(packet.sample)
        return out


def test_corrupted_input_is_rejected_counted_and_never_applied(
    bench, start_driver, graph, tmp_path: Path
) -> None:
    link = tmp_path / "device"
    # Clean until the run is set up (a damaged reset ACK would only cost a retry), then 20 %
    # damaged.
    outbound = RecordingCorruption(seed=21)
    inbound = FrameCorruption(seed=22)
    simulator = DeviceSimulator(
        bench,
        DeviceConfig(control_period=PERIOD),
        link_path=link,
        record=True,
        corrupt_output=outbound,
        corrupt_input=inbound,
    )
    commanded: set[float] = {0.0}

    def answer(state: PlantState) -> float:
        voltage = 1.0 + (state.step % 50) * 0.02
        commanded.add(float(np.float32(voltage)))
        return voltage

    with simulator:
        driver = start_driver(link, *TIMEOUTS)
        side = Bench(graph, answer=answer)
        side.wait_ready(driver)
        assert side.reset().success
        for corruption in (outbound, inbound):
            corruption.flip = corruption.truncate = corruption.garbage = (
                corruption.wrong_version
            ) = 0.05
        assert graph.wait_for(lambda: len(side.states) >= 250, 30.0), driver.log_text()[-3000:]
        link_status = side.wait_status(
            "tirebench: device link", lambda s: int(values(s)["rejected_version"]) > 0, 5.0
        )
        truth = device_truth(simulator)
    # After the device's thread stopped: it damages a frame (counted) just before feeding it to
    # the firmware, so a snapshot while it runs can fall between the two.
    device_rejected = dict(simulator.firmware.decoder.counters.rejected)
    assert driver.is_running()
    assert "Traceback" not in driver.log_text()
    counts = values(link_status)
    assert int(counts["frames_rejected"]) > 0 and int(counts["lost_samples"]) > 0
    # The driver's rejections by reason cover the kinds injected.
    assert int(counts["rejected_version"]) <= outbound.counts["wrong_version"]
    assert (
        int(counts["rejected_crc"])
        + int(counts["rejected_cobs"])
        + int(counts["rejected_length"])
        + int(counts["rejected_too_short"])
        > 0
    )
    # Every published sample came from an intact frame, and carries a physical state.
    reset_sample = next(
        r.sample for r in truth.values() if r.tire_speed == 60.0 and r.roller_speed == 20.0
    )
    for state in side.states:
        assert reset_sample + state.step in outbound.intact_samples
        assert (
            abs(state.tire_speed) < 200
            and abs(state.roller_speed) < 70
            and math.isfinite(state.current)
        )
    # The device applied only voltages the test commanded (or 0 V), never one from a damaged frame.
    applied = {r.applied_voltage for r in truth.values()}
    assert applied <= commanded, applied - commanded
    assert device_rejected["version"] == inbound.counts["wrong_version"] > 0


def test_an_encoder_offset_and_a_stall_are_logged_counted_and_flagged_never_published_as_motion(
    bench, start_driver, graph, tmp_path: Path
) -> None:
    """Issue 18: after an offset of 10⁶ counts and after a 0.9 s stall (one launch for both),
    every published ω1, ω2 is within 2 % of the device's truth or flagged as re-initialising."""
    link = tmp_path / "device"
    simulator = DeviceSimulator(
        bench, DeviceConfig(control_period=PERIOD), link_path=link, record=True
    )
    device_link = "tirebench: device link"
    with simulator:
        # The link outlasts the stall (a 1 s link timeout would make it a reconnect instead).
        driver = start_driver(link, *TIMEOUTS, "link_timeout:=3.0")
        side = Bench(graph, answer=lambda state: 3.0)
        side.wait_ready(driver)
        assert side.reset().success
        assert graph.wait_for(lambda: len(side.states) >= 60, 20.0), driver.log_text()[-3000:]
        before_jump = side.states[-1].step
        simulator.call(lambda fw: fw.inject_encoder_offset(tire=10**6))
        side.wait_status(device_link, lambda s: values(s)["encoder_rereferences"] == "1", 10.0)
        count = len(side.states)
        assert graph.wait_for(lambda: len(side.states) >= count + 40, 10.0)
        before_stall = side.states[-1].step
        simulator.call(lambda fw: fw.stall_reports(0.9))
        side.wait_status(device_link, lambda s: values(s)["estimator_restarts"] == "1", 10.0)
        count = len(side.states)
        assert graph.wait_for(lambda: len(side.states) >= count + 40, 10.0)
        counts = values(side.wait_status(device_link, lambda s: True, 5.0))
        truth = device_truth(simulator)
    log = driver.log_text()
    assert "implausible sample" in log and "encoder reference jumped (tire by +" in log, log[-3000:]
    assert "periods since the last accepted sample" in log
    assert int(counts["implausible_samples"]) >= 2 and counts["encoder_rereferences"] == "1"
    assert counts["estimator_restarts"] == "1" and int(counts["reinitialising_samples"]) > 0
    reset_sample = next(
        r.sample for r in truth.values() if r.tire_speed == 60.0 and r.roller_speed == 20.0
    )
    flagged = {"jump": 0, "stall": 0}
    for state in side.states[10:]:
        if state.speed_estimate_reinitialising:
            flagged["jump" if state.step < before_stall else "stall"] += 1
            continue
        record = truth[reset_sample + state.step]
        assert state.tire_speed == pytest.approx(record.tire_speed, rel=0.02), state.step
        assert state.roller_speed == pytest.approx(record.roller_speed, rel=0.02), state.step
    assert flagged["jump"] > 0 and flagged["stall"] > 0, flagged
    # Nothing flagged before the first fault; the stall left a gap in the steps, not a transient.
    assert all(not s.speed_estimate_reinitialising for s in side.states if s.step <= before_jump)
    after = [s.step for s in side.states if s.step >= before_stall]
    assert max(np.diff(after)) > 0.8 / PERIOD


def test_unplug_is_reported_and_replug_resumes_at_zero_volts(
    bench, start_driver, graph, tmp_path: Path
) -> None:
    link = tmp_path / "device"
    simulator = DeviceSimulator(
        bench, DeviceConfig(control_period=PERIOD), link_path=link, record=True
    )
    answering = [True]
    with simulator:
        driver = start_driver(link, *TIMEOUTS, "reconnect_interval:=0.1")
        side = Bench(graph, answer=lambda state: 4.0 if answering[0] else None)
        side.wait_ready(driver)
        assert side.reset().success
        assert graph.wait_for(lambda: len(side.states) >= 60, 20.0)
        simulator.unplug()
        lost = side.wait_status(
            "tirebench: device link", lambda s: s.level == DiagnosticStatus.ERROR, 5.0
        )
        before = side.states[-1]
        answering[0] = False
        count = len(side.states)
        graph.spin(0.5)
        assert len(side.states) <= count + 1  # no samples while the device is away
        side.command(before.step, 4.0)  # a late answer to a pre-unplug step: must not be applied
        simulator.plug()
        assert graph.wait_for(lambda: len(side.states) > count + 40, 20.0), driver.log_text()[
            -3000:
        ]
        resumed = [s for s in side.states if s.step > before.step]
        side.command(resumed[-1].step, 4.0)  # a fresh answer
        answering[0] = True
        assert graph.wait_for(lambda: side.states[-1].applied_voltage == 4.0, 5.0)
        back = side.wait_status(
            "tirebench: device link", lambda s: s.level != DiagnosticStatus.ERROR, 5.0
        )
        truth = device_truth(simulator)
    # Reported at once ("lost: read failed"), then while retrying ("not available").
    assert str(link) in lost.message and ("lost" in lost.message or "not available" in lost.message)
    assert f"device {link} lost: " in driver.log_text()
    assert values(back)["connects"] == "2"
    # After the reconnect: 0 V on every sample until the fresh command, on the device too.
    fresh_step = next(
        s.step for s in side.states if s.step > before.step and s.applied_voltage == 4.0
    )
    quiet = [s for s in resumed if s.step < fresh_step - 1]
    assert quiet and all(s.applied_voltage == 0.0 for s in quiet)
    reset_sample = next(
        r.sample for r in truth.values() if r.tire_speed == 60.0 and r.roller_speed == 20.0
    )
    assert all(
        truth[reset_sample + s.step].applied_voltage == 0.0
        for s in quiet
        if reset_sample + s.step in truth
    )
    assert resumed[0].step > before.step + 0.3 / PERIOD  # steps kept counting through the gap


def test_device_watchdog_trips_when_the_driver_stops_and_reset_clears_it(
    bench, start_driver, graph, tmp_path: Path
) -> None:
    link = tmp_path / "device"
    watchdog = 0.5
    simulator = DeviceSimulator(
        bench, DeviceConfig(control_period=PERIOD), link_path=link, record=True
    )
    with simulator:
        driver = start_driver(link, "command_timeout:=0.2", f"device_watchdog_timeout:={watchdog}")
        side = Bench(graph, answer=lambda state: 5.0)
        side.wait_ready(driver)
        assert side.reset().success
        assert graph.wait_for(lambda: len(side.states) >= 60, 20.0)
        assert not simulator.call(lambda fw: fw.faults)
        driver.signal_group(signal.SIGSTOP)
        try:
            tripped = graph.wait_for(
                lambda: bool(simulator.call(lambda fw: fw.faults & P.Fault.WATCHDOG)), 5.0
            )
            observed = time.monotonic()
            last_command = simulator.call(lambda fw: fw.last_command_time)
        finally:
            driver.signal_group(signal.SIGCONT)
        assert tripped
        after_trip = simulator.call(
            lambda fw: [r for r in fw.records if r.faults & P.Fault.WATCHDOG]
        )
        # The driver sees the latched fault: flagged samples and a WARN on the link.
        fault = side.wait_status("tirebench: device link", lambda s: "WATCHDOG" in s.message, 10.0)
        assert graph.wait_for(
            lambda: side.states[-1].command_timeout and side.states[-1].applied_voltage == 0.0, 5.0
        )
        response = side.reset(step=1000)
        assert response.success, response.message
        assert graph.wait_for(
            lambda: side.states[-1].step > 1020 and side.states[-1].applied_voltage == 5.0, 10.0
        )
    # Tripped one watchdog timeout after the last command the device accepted (observed by polling).
    assert watchdog <= observed - last_command < watchdog + 0.5
    assert after_trip and all(r.applied_voltage == 0.0 for r in after_trip[1:])
    assert fault.level == DiagnosticStatus.WARN
    assert not side.states[-1].command_timeout


def test_invalid_driver_parameters_fail_at_start_with_the_name(
    start_driver, tmp_path: Path
) -> None:
    driver = start_driver(tmp_path / "none", "velocity_estimator:=median")
    assert driver.wait(30.0) == 2
    assert "velocity_estimator" in driver.log_text() and "allowed" in driver.log_text()
