"""The driver's logic and the firmware model joined by an in-memory serial line, on simulated time.

:class:`LoopbackBench` is the hardware-in-the-loop stack without processes,
threads or a pty: every packet the :class:`~.driver_core.DriverCore` sends is
encoded to bytes, optionally damaged (:mod:`.fault_injection`), and fed to the
:class:`~.device_firmware.DeviceFirmware`; every frame the firmware queues is
decoded by a host-side :class:`~.protocol.FrameDecoder` and handed back to the
core.  Both sides read one simulated clock, advanced by one control period
per :meth:`LoopbackBench.advance`, so a run is deterministic and as fast as
the code allows.  Used by the tests and ``bench/bench_hardware_loop.py``;
the real driver (:mod:`tirebench_plant.driver_node`) runs the same core and
firmware across a pseudo-terminal.
"""

from __future__ import annotations

from tirebench_model.parameters import BenchParameters

from .device_firmware import DeviceConfig, DeviceFirmware
from .driver_core import DriverCore, DriverSettings, PlantSample
from .fault_injection import FrameCorruption, StreamCorruptor
from .link import LinkError
from .protocol import (
    PROTOCOL_VERSION,
    AckPacket,
    ClearFaultsPacket,
    ConfigureFlags,
    ConfigurePacket,
    Direction,
    Fault,
    FrameDecoder,
    HelloPacket,
    InfoPacket,
    Packet,
    encode_frame,
)


class LoopbackBench:
    """See the module docstring.

    Args:
        params: the bench (for both the firmware's physics and the driver).
        device: the simulated device (its pacing is irrelevant here: the
            caller steps it).
        settings: the driver's settings.
        corrupt_output / corrupt_input: damage device→host / host→device frames.
        record: keep the firmware's per-sample truth.
    """

    def __init__(
        self,
        params: BenchParameters,
        device: DeviceConfig | None = None,
        settings: DriverSettings | None = None,
        *,
        corrupt_output: FrameCorruption | None = None,
        corrupt_input: FrameCorruption | None = None,
        record: bool = True,
    ) -> None:
        self.firmware = DeviceFirmware(params, device, record=record)
        self.now = 0.0
        self.events: list[tuple[str, str]] = []
        self.core = DriverCore(
            params,
            settings,
            send=self._send,
            clock=lambda: self.now,
            on_event=lambda kind, message: self.events.append((kind, message)),
        )
        self.decoder = FrameDecoder(accept=Direction.DEVICE_TO_HOST)
        self.corrupt_output = StreamCorruptor(corrupt_output) if corrupt_output else None
        self.corrupt_input = StreamCorruptor(corrupt_input) if corrupt_input else None
        self.samples: list[PlantSample] = []
        self.connected = False
        self._handshake_packets: list[Packet] | None = None

    # -- the wire --------------------------------------------------------------------
    def _send(self, packet: Packet) -> None:
        data = encode_frame(packet)
        if self.corrupt_input is not None:
            data = self.corrupt_input(data)
        self.firmware.receive(data, self.now)
        self.pump()

    def pump(self, corrupt: bool = True) -> list[PlantSample]:
        """Deliver what the firmware queued to the driver; the samples it publishes."""
        data = self.firmware.take_output()
        if not self.connected and self._handshake_packets is None:
            return []  # nobody is listening: what the device sends is lost
        if corrupt and self.corrupt_output is not None and data:
            data = self.corrupt_output(data)
        published = []
        for packet in self.decoder.feed(data):
            if self._handshake_packets is not None:
                self._handshake_packets.append(packet)
                continue
            sample = self.core.on_packet(packet, self.now)
            if sample is not None:
                published.append(sample)
                self.samples.append(sample)
                self.core.poll(self.now, sample_arrived=True)
        return published

    def _request(self, packet: Packet, answer: type) -> Packet:
        self._handshake_packets = []
        try:
            # The handshake is never damaged: the injectors count the run's frames only.
            self.firmware.receive(encode_frame(packet), self.now)
            self.pump(corrupt=False)
            answers = [p for p in self._handshake_packets if isinstance(p, answer)]
        finally:
            self._handshake_packets = None
        if not answers:
            raise LinkError(f"no {answer.__name__} answer to {packet.TYPE.name}")
        return answers[0]

    # -- session ---------------------------------------------------------------------
    def connect(self) -> InfoPacket:
        """The driver's handshake (as :class:`~.link_supervisor.LinkSupervisor` does it)."""
        self.firmware.take_output()  # the port is flushed on opening
        info = self._request(HelloPacket(PROTOCOL_VERSION, 1), InfoPacket)
        assert isinstance(info, InfoPacket)
        watchdog_ms = self.core.session_watchdog_ms(info)
        for packet in (
            ConfigurePacket(
                self.core.next_request_seq(), watchdog_ms, int(ConfigureFlags.STREAMING)
            ),
            ClearFaultsPacket(self.core.next_request_seq(), int(Fault.WATCHDOG)),
        ):
            ack = self._request(packet, AckPacket)
            assert isinstance(ack, AckPacket) and ack.result == 0, ack
        self.core.on_connected(info)
        self.connected = True
        return info

    def disconnect(self) -> None:
        """The cable is pulled: both ends notice."""
        self.connected = False
        self.firmware.disconnect()
        self.core.on_disconnected()
        self.decoder.reset()

    def reset(
        self,
        tire_speed: float,
        roller_speed: float,
        current: float,
        *,
        steady: bool = True,
        step: int = 0,
        time: float = 0.0,
    ) -> tuple[bool, str]:
        return self.core.reset(
            tire_speed=tire_speed,
            roller_speed=roller_speed,
            current=current,
            steady=steady,
            step=step,
            time_=time,
            timeout=0.0,
        )

    # -- time --------------------------------------------------------------------------
    def report(self) -> list[PlantSample]:
        """The device sends its current sample; what the driver publishes from it."""
        self.firmware.report_sample()
        return self.pump()

    def command(self, step: int, voltage: float) -> bool:
        """A controller's MotorCommand for ``step``."""
        return self.core.on_command(step, voltage, self.now)

    def advance(self, dt: float | None = None) -> list[PlantSample]:
        """One device period of simulated time (``dt`` [s] of clock first, default none), then its
        STATE."""
        if dt:
            self.now += dt
            self.core.poll(self.now)
        self.firmware.advance(self.now)
        self.now += self.firmware.period
        self.core.poll(self.now)
        return self.report()
