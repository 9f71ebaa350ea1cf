"""The driver's link thread: connect, read, time out, reconnect — forever, never crashing.

:class:`LinkSupervisor` runs on its own thread and is the only reader of the
serial port.  Its loop:

1. Not connected: open the port and handshake (HELLO → INFO; CONFIGURE the
   watchdog and streaming → ACK; CLEAR_FAULTS WATCHDOG → ACK: a watchdog
   trip is expected after the link was down), then
   :meth:`DriverCore.on_connected`.  On failure retry every
   ``reconnect_interval``.
2. Connected: read what arrived (≤ ``read_timeout``), hand every packet to
   the core, publish the samples it returns and let it answer timeouts
   (:meth:`DriverCore.poll`).
3. The port failing (device unplugged: EIO) or no valid frame for
   ``link_timeout`` → close, :meth:`DriverCore.on_disconnected`, back to 1.
4. No packet sent for ``heartbeat_interval`` (e.g. while not running):
   HEARTBEAT, so a silent device is noticed either way.

Every state change is reported through ``on_event(kind, message)`` with
kind ``connected`` or ``disconnected``; the node logs it and publishes
diagnostics at once.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from tirebench_model.timing import LatencyRing

from .driver_core import DriverCore, PlantSample
from .link import DeviceLink, LinkError
from .protocol import ClearFaultsPacket, ConfigureFlags, ConfigurePacket, Fault, HeartbeatPacket


class LinkSupervisor:
    """See the module docstring."""

    def __init__(
        self,
        link: DeviceLink,
        core: DriverCore,
        *,
        on_sample: Callable[[PlantSample], None],
        on_event: Callable[[str, str], None] | None = None,
        reconnect_interval: float = 0.2,
        link_timeout: float = 1.0,
        heartbeat_interval: float = 0.1,
    ) -> None:
        for name, value in (
            ("reconnect_interval", reconnect_interval),
            ("link_timeout", link_timeout),
            ("heartbeat_interval", heartbeat_interval),
        ):
            if not (value > 0 and value < 3600):
                raise ValueError(f"{name} must be in (0, 3600) s, got {value!r}")
        self.link = link
        self.core = core
        self.on_sample = on_sample
        self.on_event = on_event or (lambda kind, message: None)
        self.reconnect_interval = reconnect_interval
        self.link_timeout = link_timeout
        self.heartbeat_interval = heartbeat_interval
        self.state = "disconnected"
        self.state_message = f"not yet connected to {link.path}"
        self.state_since = time.monotonic()
        # Per sample (issue 18): the core's work (checks, estimator) and the publication [s].
        self.estimate_time = LatencyRing(2_000)
        self.publish_time = LatencyRing(2_000)
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._heartbeat_seq = 0

    def start(self) -> LinkSupervisor:
        self._thread = threading.Thread(target=self._run_guarded, name="device-link", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """End the thread; an orderly stop commands 0 V (the watchdog would, later)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if self.link.connected:
            self.core.stop_motor()
        self.link.close()

    def _set_state(self, state: str, message: str) -> None:
        changed = state != self.state or message != self.state_message
        self.state, self.state_message = state, message
        if changed:
            self.state_since = time.monotonic()
            try:
                self.on_event(state, message)
            except (
                Exception
            ) as error:  # a reporting failure (e.g. ROS shutting down) must not stop the link
                self.error = error

    def _run_guarded(self) -> None:
        while not self._stop.is_set():
            try:
                self._run()
            except (
                Exception
            ) as error:  # never let the link thread die: report, drop the link, go on
                self.error = error
                self.link.close()
                self.core.on_disconnected()
                self._set_state("disconnected", f"link thread error (recovering): {error!r}")
                self._stop.wait(self.reconnect_interval)

    def _connect(self) -> bool:
        link, core = self.link, self.core
        try:
            info = link.connect()
            watchdog_ms = core.session_watchdog_ms(info)
            seq = core.next_request_seq()
            link.request(ConfigurePacket(seq, watchdog_ms, int(ConfigureFlags.STREAMING)), seq)
            seq = core.next_request_seq()
            link.request(ClearFaultsPacket(seq, int(Fault.WATCHDOG)), seq)
        except LinkError as error:
            link.close()
            self._set_state(
                "disconnected",
                f"device {link.path} not available: {error}; "
                f"retrying every {self.reconnect_interval:g} s",
            )
            return False
        core.on_connected(info)
        self._set_state(
            "connected",
            (
                f"connected to {link.path}: firmware "
                f"{info.firmware_version >> 8}.{info.firmware_version & 0xFF}, "
                f"period {info.control_period_us} us, encoders {info.tire_counts_per_revolution}/"
                f"{info.roller_counts_per_revolution} counts/rev, watchdog {watchdog_ms} ms; 0 V "
                "until commanded afresh"
            ),
        )
        return True

    def _lost(self, reason: str) -> None:
        self.link.close()
        self.core.on_disconnected()
        self._set_state(
            "disconnected",
            f"device {self.link.path} lost: {reason}; retrying every {self.reconnect_interval:g} s",
        )

    def _run(self) -> None:
        link, core = self.link, self.core
        while not self._stop.is_set():
            if not link.connected:
                if not self._connect():
                    self._stop.wait(self.reconnect_interval)
                continue
            try:
                packets = link.read_packets()
            except LinkError as error:
                self._lost(str(error))
                continue
            now = time.monotonic()
            for packet in packets:
                began = time.perf_counter()
                sample = core.on_packet(packet, now)
                if sample is not None:
                    estimated = time.perf_counter()
                    self.estimate_time.add(estimated - began)
                    self.on_sample(sample)
                    self.publish_time.add(time.perf_counter() - estimated)
                    core.poll(now, sample_arrived=True)
            core.poll(time.monotonic())
            if now - link.last_receive_time > self.link_timeout:
                self._lost(f"no valid frame for {self.link_timeout:g} s")
                continue
            if now - link.last_send_time > self.heartbeat_interval:
                self._heartbeat_seq = (self._heartbeat_seq + 1) % (1 << 32)
                try:
                    link.send(HeartbeatPacket(self._heartbeat_seq))
                except LinkError as error:
                    self._lost(str(error))
