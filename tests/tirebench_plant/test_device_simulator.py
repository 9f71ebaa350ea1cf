"""The device simulator behind a pseudo-terminal: link path, pacing, unplug/replug, watchdog,
CLI."""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest
import serial

from tirebench_bringup.node_process import wait_until
from tirebench_hardware import protocol as P
from tirebench_hardware.device_firmware import DeviceConfig
from tirebench_model.parameters import load_parameter_set
from tirebench_plant import device_simulator
from tirebench_plant.device_simulator import DeviceSimulator


@pytest.fixture(scope="module")
def bench():
    return load_parameter_set("bench")


class Client:
    """A raw protocol client on the simulator's link (what the driver does, by hand)."""

    def __init__(self, path: Path) -> None:
        self.port = serial.Serial(str(path), 921600, timeout=0.01)
        self.decoder = P.FrameDecoder(accept=P.Direction.DEVICE_TO_HOST)
        self.seq = 0

    def close(self) -> None:
        self.port.close()

    def send(self, packet: P.Packet) -> None:
        self.port.write(P.encode_frame(packet))

    def read(self, seconds: float) -> list[P.Packet]:
        packets: list[P.Packet] = []
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            packets += self.decoder.feed(self.port.read(max(1, self.port.in_waiting)))
        return packets

    def wait_for(self, kind: type, seconds: float = 2.0) -> P.Packet:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            for packet in self.decoder.feed(self.port.read(max(1, self.port.in_waiting))):
                if isinstance(packet, kind):
                    return packet
        raise AssertionError(f"no {kind.__name__} within {seconds} s")

    def start(self, watchdog_ms: int) -> P.InfoPacket:
        self.send(P.HelloPacket(P.PROTOCOL_VERSION, 1))
        info = self.wait_for(P.InfoPacket)
        self.send(P.ConfigurePacket(1, watchdog_ms, int(P.ConfigureFlags.STREAMING)))
        assert self.wait_for(P.AckPacket).result == P.AckResult.OK
        return info

    def command(self, sample: int, value: float) -> None:
        self.seq += 1
        self.send(P.CommandPacket(self.seq, sample, int(P.CommandMode.VOLTAGE), value))


def test_the_link_is_a_symlink_to_a_pty_streaming_in_real_time(bench, tmp_path: Path) -> None:
    link = tmp_path / "device"
    with DeviceSimulator(bench, DeviceConfig(control_period=5e-3), link_path=link):
        assert link.is_symlink() and os.readlink(link).startswith("/dev/pts/")
        client = Client(link)
        try:
            info = client.start(watchdog_ms=1000)
            assert info.control_period_us == 5000 and info.tire_counts_per_revolution == 4096
            start = time.monotonic()
            states = [p for p in client.read(0.5) if isinstance(p, P.StatePacket)]
            elapsed = time.monotonic() - start
        finally:
            client.close()
    # Consecutive samples, about one per period of wall time (a loaded machine may lag).
    assert [s.sample for s in states] == list(
        range(states[0].sample, states[0].sample + len(states))
    )
    assert 0.4 * elapsed / 5e-3 < len(states) < 1.2 * elapsed / 5e-3 + 2
    assert not link.exists()  # stop() removes the link


def test_host_pacing_advances_one_period_per_answer_and_runs_on_when_the_host_stops(
    bench, tmp_path: Path
) -> None:
    link = tmp_path / "device"
    simulator = DeviceSimulator(
        bench, DeviceConfig(pacing="host", watchdog_timeout=1.0), link_path=link, record=True
    )
    with simulator:
        client = Client(link)
        try:
            client.start(watchdog_ms=1000)
            # Until commanded the device runs in real time; SET_STATE makes it hold a sample for us.
            client.send(P.SetStatePacket(2, 30.0, 10.0, 0.0, 1))
            ack = client.wait_for(P.AckPacket)
            deadline = time.monotonic() + 2.0
            while (state := client.wait_for(P.StatePacket)).sample != ack.sample:
                assert time.monotonic() < deadline
            samples = [state.sample]
            client.command(state.sample, 2.0)
            for _ in range(30):
                state = client.wait_for(P.StatePacket)
                samples.append(state.sample)
                time.sleep(0.01)  # a slow host: the device waits, it does not run ahead
                client.command(state.sample, 2.0)
            assert samples == list(range(ack.sample, ack.sample + 31))
            # Applied over the period of the sample it answers (no delay in host pacing).
            answered = [
                r for r in simulator.call(lambda fw: list(fw.records)) if r.sample > ack.sample
            ]
            assert [r.applied_voltage for r in answered[:30]] == [2.0] * 30
            # The host goes quiet: after the watchdog the device trips and runs on in real time.
            fault = client.wait_for(P.FaultPacket, seconds=3.0)
            assert fault.raised & P.Fault.WATCHDOG
            # It runs on without answers: states keep coming (at the suite's load this process
            # may take them slower than the device's 1 kHz, so read until 51 are in).
            later: list[P.StatePacket] = []
            deadline = time.monotonic() + 10.0
            while len(later) <= 50 and time.monotonic() < deadline:
                later += [p for p in client.read(0.3) if isinstance(p, P.StatePacket)]
            assert len(later) > 50 and all(s.applied_voltage == 0.0 for s in later)
        finally:
            client.close()


def test_unplug_fails_the_port_and_replug_brings_a_new_pty_behind_the_same_link(
    bench, tmp_path: Path
) -> None:
    link = tmp_path / "device"
    simulator = DeviceSimulator(bench, DeviceConfig(control_period=2e-3), link_path=link)
    with simulator:
        client = Client(link)
        info = client.start(watchdog_ms=1000)
        sample_before = client.wait_for(P.StatePacket).sample
        simulator.unplug()
        # pyserial reports the hang-up as SerialException from read() or OSError (EIO) from
        # in_waiting's ioctl, whichever comes first; the driver's link treats both as "gone".
        with pytest.raises((serial.SerialException, OSError)):
            client.read(1.0)
        client.close()
        assert wait_until(lambda: not link.exists(), 2.0)
        time.sleep(0.1)
        simulator.plug()
        assert wait_until(link.is_symlink, 2.0)
        client = Client(link)
        try:
            again = client.start(watchdog_ms=1000)
            sample_after = client.wait_for(P.StatePacket).sample
        finally:
            client.close()
    assert again.boot_id == info.boot_id  # the same device, not rebooted ...
    assert sample_after - sample_before >= 0.1 / 2e-3 * 0.5  # ... that kept running while unplugged


def test_watchdog_trips_in_real_time_when_the_client_stops_sending(bench, tmp_path: Path) -> None:
    link = tmp_path / "device"
    simulator = DeviceSimulator(
        bench, DeviceConfig(control_period=2e-3), link_path=link, record=True
    )
    with simulator:
        client = Client(link)
        try:
            client.start(watchdog_ms=100)
            for _ in range(20):
                state = client.wait_for(P.StatePacket)
                client.command(state.sample, 5.0)
            stopped_at = time.monotonic()
            fault = client.wait_for(P.FaultPacket, seconds=2.0)
            detected = time.monotonic() - stopped_at
        finally:
            client.close()
    assert fault.raised == P.Fault.WATCHDOG
    assert 0.1 <= detected < 1.0
    records = simulator.firmware.records
    assert any(r.applied_voltage == 5.0 for r in records)
    assert records[-1].applied_voltage == 0.0 and records[-1].faults & P.Fault.WATCHDOG


def test_damaged_input_is_counted_in_the_state_rx_errors(bench, tmp_path: Path) -> None:
    link = tmp_path / "device"
    with DeviceSimulator(bench, DeviceConfig(control_period=2e-3), link_path=link):
        client = Client(link)
        try:
            client.start(watchdog_ms=1000)
            client.port.write(b"\x11\x22\x33\x00" + P.encode_frame(P.HeartbeatPacket(1), version=9))
            assert wait_until(
                lambda: any(
                    isinstance(p, P.StatePacket) and p.rx_errors == 2 for p in client.read(0.05)
                ),
                2.0,
            )
        finally:
            client.close()


def _cli(node_launcher, link: Path, *args: str):
    command = [
        sys.executable,
        "-m",
        "tirebench_plant.device_simulator",
        "--link",
        str(link),
        *args,
    ]
    return node_launcher.run_command("device_sim", command)


def test_cli_runs_toggles_on_sigusr1_and_stops_on_sigint(node_launcher, tmp_path: Path) -> None:
    link = tmp_path / "cli-device"
    process = _cli(node_launcher, link, "--period", "0.005", "--tire-cpr", "1024")
    assert wait_until(link.is_symlink, 20.0), process.log_text()
    client = Client(link)
    try:
        assert client.start(watchdog_ms=1000).tire_counts_per_revolution == 1024
    finally:
        client.close()
    process.process.send_signal(signal.SIGUSR1)
    assert wait_until(lambda: not link.exists(), 5.0)
    process.process.send_signal(signal.SIGUSR1)
    assert wait_until(link.is_symlink, 5.0)
    process.process.send_signal(signal.SIGINT)
    assert process.wait(10.0) == 0
    assert "stopped after" in process.log_text()
    assert (
        "not energy-conserving" in process.log_text()
    )  # the bench set's K_f != K_m, said at start


@pytest.mark.parametrize(
    "args, message",
    [
        (["--params", "no_such_set"], "unknown parameter set"),
        (["--period", "5"], "control_period must be in"),
        (["--tire-cpr", "0"], "counts_per_revolution must be an integer"),
    ],
)
def test_cli_refuses_bad_arguments(tmp_path: Path, capsys, args: list[str], message: str) -> None:
    assert device_simulator.main(["--link", str(tmp_path / "x"), *args]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
