"""The host's end of the serial line: open, handshake, frames in and out, loss detection.

:class:`DeviceLink` owns one ``serial.Serial`` (pyserial) on the device path
(a USB CDC port, or the device simulator's pty symlink).  It knows nothing of
the bench: it opens the port, runs the handshake of docs/hardware_protocol.md
(HELLO → INFO, CONFIGURE → ACK), sends packets and returns the packets it
decodes.  Every failure of the port (the device unplugged: EIO on read or
write, the path gone) raises :class:`LinkError` and closes the port, so the
owner can reconnect by calling :meth:`DeviceLink.connect` again.

Thread safety: one thread reads (:meth:`read_packets`); any thread may
:meth:`send` (writes are serialised by a lock).
"""

from __future__ import annotations

import random
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import serial

from tirebench_model.timing import LatencyRing

from .protocol import (
    PROTOCOL_VERSION,
    AckPacket,
    AckResult,
    Direction,
    FrameDecoder,
    HelloPacket,
    InfoPacket,
    Packet,
    PacketType,
    encode_frame,
)


class LinkError(RuntimeError):
    """The device cannot be reached (not there, gone, or not answering the protocol)."""


@dataclass
class LinkCounters:
    connects: int = 0
    disconnects: int = 0
    frames_sent: int = 0
    bytes_sent: int = 0


class DeviceLink:
    """See the module docstring.

    Args:
        path: the serial device (or symlink to it).
        baudrate: line rate (ignored by USB CDC and ptys; matters on a UART).
        read_timeout: longest a :meth:`read_packets` call blocks [s].
        handshake_timeout: longest wait for each handshake answer [s].
    """

    def __init__(
        self,
        path: str,
        *,
        baudrate: int = 921600,
        read_timeout: float = 0.002,
        handshake_timeout: float = 0.5,
    ) -> None:
        self.path = str(path)
        self.baudrate = int(baudrate)
        self.read_timeout = float(read_timeout)
        self.handshake_timeout = float(handshake_timeout)
        self.decoder = FrameDecoder(accept=Direction.DEVICE_TO_HOST)
        self.counters = LinkCounters()
        # The serial path's own time (issue 18): one write, one read's decode [s].
        self.write_time = LatencyRing(2_000)
        self.decode_time = LatencyRing(2_000)
        self.info: InfoPacket | None = None
        self.last_error = ""
        self.last_receive_time = -float("inf")
        self.last_send_time = -float("inf")
        self._port: serial.Serial | None = None
        self._write_lock = threading.Lock()

    @property
    def connected(self) -> bool:
        return self._port is not None and self.info is not None

    # -- opening -----------------------------------------------------------------
    def connect(self) -> InfoPacket:
        """Open the port and exchange HELLO/INFO; the device's INFO.

        Raises:
            LinkError: the port cannot be opened or the device does not answer.
        """
        self.close()
        try:
            port = serial.Serial(
                self.path,
                self.baudrate,
                timeout=self.read_timeout,
                write_timeout=1.0,
                exclusive=True,
            )
        except (serial.SerialException, OSError, ValueError) as error:
            raise LinkError(f"cannot open {self.path}: {error}") from error
        self._port = port
        try:
            port.reset_input_buffer()  # frames queued while nobody listened are stale
        except (serial.SerialException, OSError) as error:
            self._fail(f"{self.path}: {error}")
        self.decoder.reset()
        nonce = random.getrandbits(32)
        self.send(HelloPacket(PROTOCOL_VERSION, nonce))
        info = self.wait_for(lambda p: isinstance(p, InfoPacket), self.handshake_timeout)
        if info is None:
            self._fail(
                f"{self.path}: no INFO answer to HELLO within {self.handshake_timeout} s "
                f"(rejected frames: {self.decoder.counters.frames_rejected})"
            )
        assert isinstance(info, InfoPacket)
        self.info = info
        self.counters.connects += 1
        return info

    def request(self, packet: Packet, seq: int, timeout: float | None = None) -> AckPacket:
        """Send a request and wait for its ACK (during the handshake, before streaming matters).

        Raises:
            LinkError: no ACK in time, or the device refused (result ≠ OK).
        """
        self.send(packet)
        ack = self.wait_for(
            lambda p: isinstance(p, AckPacket) and p.request_type == packet.TYPE and p.seq == seq,
            self.handshake_timeout if timeout is None else timeout,
        )
        if ack is None:
            self._fail(
                f"{self.path}: no ACK to {packet.TYPE.name} within {self.handshake_timeout} s"
            )
        assert isinstance(ack, AckPacket)
        if ack.result != AckResult.OK:
            self._fail(
                f"{self.path}: device refused {packet.TYPE.name}: {AckResult(ack.result).name}"
            )
        return ack

    def wait_for(self, predicate: Callable[[Packet], bool], timeout: float) -> Packet | None:
        """Read until a packet satisfies ``predicate`` (others are dropped) or ``timeout``
        passes."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for packet in self.read_packets():
                if predicate(packet):
                    return packet
        return None

    def close(self) -> None:
        port, self._port = self._port, None
        if port is not None:
            self.counters.disconnects += self.info is not None
            try:
                port.close()
            except (serial.SerialException, OSError):
                pass
        self.info = None

    def _fail(self, message: str) -> None:
        self.last_error = message
        self.close()
        raise LinkError(message)

    # -- traffic -------------------------------------------------------------------
    def send(self, packet: Packet) -> None:
        frame = encode_frame(packet)
        with self._write_lock:
            port = self._port
            if port is None:
                raise LinkError(f"{self.path}: not connected")
            try:
                began = time.perf_counter()
                port.write(frame)
                self.write_time.add(time.perf_counter() - began)
            except (serial.SerialException, OSError) as error:
                self._fail(f"{self.path}: write failed: {error}")
            self.counters.frames_sent += 1
            self.counters.bytes_sent += len(frame)
            self.last_send_time = time.monotonic()

    def read_packets(self) -> list[Packet]:
        """Packets decoded from what arrives within ``read_timeout`` (damaged frames counted,
        dropped)."""
        port = self._port
        if port is None:
            raise LinkError(f"{self.path}: not connected")
        try:
            data = port.read(max(1, port.in_waiting))
        except (serial.SerialException, OSError, TypeError) as error:
            # TypeError: pyserial reading a port closed under it by another thread.
            self._fail(f"{self.path}: read failed (device gone?): {error}")
        began = time.perf_counter()
        packets = self.decoder.feed(data) if data else []
        if packets:
            self.decode_time.add(time.perf_counter() - began)
            self.last_receive_time = time.monotonic()
        return packets


def is_ack_for(packet: Packet, request_type: PacketType, seq: int) -> bool:
    return (
        isinstance(packet, AckPacket) and packet.request_type == request_type and packet.seq == seq
    )
