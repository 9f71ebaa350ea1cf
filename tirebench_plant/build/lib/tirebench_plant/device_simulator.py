"""The bench behind a pseudo-terminal: a stand-in for the microcontroller on USB.

:class:`DeviceSimulator` runs a :class:`~.device_firmware.DeviceFirmware` (the
protocol, watchdog and sensors, with the bench model behind them) on a
thread, talking over the master side of a pseudo-terminal.  The slave side
is reachable through a stable symlink (``link_path``), as udev's
``/dev/serial/by-id/...`` is for the real board, so the driver opens the
same path across "unplug" and "replug" even though each new pty has another
``/dev/pts/N``.

Timing (``DeviceConfig.pacing``):

``realtime``
    One tick every control period of wall time, like the firmware's timer
    interrupt: STATE k goes out, the newest command received so far is
    applied over period k (a one-period delay on a real link), repeat.
``host``
    Hardware-in-the-loop on simulated time: after STATE k the device waits
    for the host's COMMAND answering sample k and applies it over period k
    (no delay), so a run does not depend on the host's speed.  The wait
    is bounded by the watchdog: if the answer does not come within the
    watchdog timeout, the watchdog trips and the device runs on in real
    time with the motor stopped.  With no host at all (no command since
    the session start) it runs in real time.  After SET_STATE it holds the new state
    (no watchdog: the physics is frozen) until the first command, repeating
    that sample's STATE every 0.1 s in case its frame was lost.

Unplug (:meth:`DeviceSimulator.unplug`): the pty is closed and the symlink
removed; the driver's reads fail as they do when a USB device goes away.
The bench runs on (its watchdog trips).  :meth:`DeviceSimulator.plug`
makes a new pty behind the same symlink; the device starts a new session
(streaming off until the host configures it).

The CLI (``tirebench device-sim``, :func:`main`) runs one in the
foreground; SIGUSR1 toggles unplug/replug, SIGINT/SIGTERM stop it.
"""

from __future__ import annotations

import argparse
import errno
import math
import os
import select
import signal
import sys
import tempfile
import threading
import time
import tty
from collections.abc import Callable, Sequence
from pathlib import Path

from tirebench_hardware.device_firmware import PACINGS, DeviceConfig, DeviceFirmware
from tirebench_hardware.fault_injection import FrameCorruption, StreamCorruptor
from tirebench_model.calibration import LinearCalibration
from tirebench_model.parameters import BenchParameters, ParameterError, load_parameter_set
from tirebench_model.sensor_models import (
    AnalogSensorModel,
    EncoderModel,
    default_load_cell,
    default_torque_sensor,
)
from tirebench_node import realtime

#: Bytes queued for a host that does not read before frames are dropped (whole).
OUTPUT_BUFFER_LIMIT = 64 * 1024
#: Realtime pacing: a tick this many periods late resynchronises (counted as an overrun).
RESYNC_PERIODS = 10
#: Host pacing, frozen after SET_STATE: the current sample's STATE is repeated this often [s].
HOLD_REPEAT_INTERVAL = 0.1


def default_link_path() -> Path:
    """``<tmp>/tirebench-device-<uid>``: where the simulator's symlink goes by default."""
    return Path(tempfile.gettempdir()) / f"tirebench-device-{os.getuid()}"


class PseudoTerminal:
    """A pty whose slave is reachable through a symlink; the master side is ours."""

    def __init__(self, link_path: Path) -> None:
        self.link_path = Path(link_path)
        self.master: int | None = None
        self._slave: int | None = None
        self.slave_name = ""
        self._pending = bytearray()
        self.dropped_frames = 0

    @property
    def is_open(self) -> bool:
        return self.master is not None

    def open(self) -> str:
        master, slave = os.openpty()
        # Raw at once: the line discipline must not echo, translate or buffer our bytes
        # before the driver opens the port (pyserial sets raw mode too, later).
        tty.setraw(slave)
        os.set_blocking(master, False)
        self.master, self._slave = master, slave
        self.slave_name = os.ttyname(slave)
        self.link_path.parent.mkdir(parents=True, exist_ok=True)
        temporary = self.link_path.with_name(f".{self.link_path.name}.{os.getpid()}.tmp")
        if temporary.is_symlink() or temporary.exists():
            temporary.unlink()
        os.symlink(self.slave_name, temporary)
        os.replace(temporary, self.link_path)  # atomic: the path never names a stale pty
        self._pending.clear()
        return self.slave_name

    def close(self) -> None:
        """Unplug: close both ends (the driver's reads fail with EIO) and remove the symlink."""
        try:
            if self.link_path.is_symlink() and os.readlink(self.link_path) == self.slave_name:
                self.link_path.unlink()
        except OSError:
            pass
        for fd in (self.master, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self.master = self._slave = None
        self._pending.clear()

    def read(self) -> bytes:
        if self.master is None:
            return b""
        chunks = []
        while True:
            try:
                chunk = os.read(self.master, 4096)
            except BlockingIOError:
                break
            except OSError as error:
                if error.errno == errno.EIO:  # no slave open (cannot happen while we hold one)
                    break
                raise
            if not chunk:
                break
            chunks.append(chunk)
        return b"".join(chunks)

    def write(self, frames: bytes) -> None:
        """Queue and write; a host that does not read loses whole frames, never parts of one."""
        if self.master is None:
            return
        if frames:
            if len(self._pending) + len(frames) > OUTPUT_BUFFER_LIMIT:
                self.dropped_frames += frames.count(b"\x00")
            else:
                self._pending += frames
        while self._pending:
            try:
                written = os.write(self.master, self._pending)
            except BlockingIOError:
                break
            if written <= 0:
                break
            del self._pending[:written]


class DeviceSimulator:
    """A :class:`DeviceFirmware` on a thread behind a pseudo-terminal (module docstring).

    Args:
        params: the simulated bench.
        config: the device.
        link_path: the stable symlink (default :func:`default_link_path`).
        record: keep the firmware's per-sample truth (``firmware.records``).
        corrupt_output: damage frames sent to the host (tests).
        corrupt_input: damage frames received from the host before decoding (tests).
        initial_state: (ω1 [rad/s], ω2 [rad/s], i [A]) at power-up, friction
            at steady state; default at rest.
    """

    def __init__(
        self,
        params: BenchParameters,
        config: DeviceConfig | None = None,
        *,
        link_path: Path | str | None = None,
        record: bool = False,
        corrupt_output: FrameCorruption | None = None,
        corrupt_input: FrameCorruption | None = None,
        initial_state: tuple[float, float, float] | None = None,
    ) -> None:
        self.firmware = DeviceFirmware(params, config, record=record)
        if initial_state is not None:
            tire_speed, roller_speed, current = initial_state
            self.firmware.simulator.reset(
                tire_speed=tire_speed, roller_speed=roller_speed, current=current
            )
        self.config = self.firmware.config
        self.link_path = Path(link_path) if link_path is not None else default_link_path()
        self.port = PseudoTerminal(self.link_path)
        self.corrupt_output = StreamCorruptor(corrupt_output) if corrupt_output else None
        self.corrupt_input = StreamCorruptor(corrupt_input) if corrupt_input else None
        self.overruns = 0
        self.ticks = 0
        #: Realtime pacing: the tick blocks until this long before it, then spins [s].
        self.busy_wait = realtime.DEFAULT_BUSY_WAIT
        self._last_report = -math.inf
        self.error: BaseException | None = None
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._want_plugged = True
        self._thread: threading.Thread | None = None
        self._wake_read, self._wake_write = os.pipe()
        os.set_blocking(self._wake_read, False)
        os.set_blocking(self._wake_write, False)

    # -- control -----------------------------------------------------------------
    def start(self) -> DeviceSimulator:
        """Open the pty and run the device on a background thread."""
        if self._thread is not None:
            raise RuntimeError("device simulator already started")
        self.port.open()
        self._thread = threading.Thread(
            target=self._run_guarded, name="device-simulator", daemon=True
        )
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._wake()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self.port.close()
        for fd in (self._wake_read, self._wake_write):
            try:
                os.close(fd)
            except OSError:
                pass
        self._wake_read = self._wake_write = -1

    def __enter__(self) -> DeviceSimulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def unplug(self) -> None:
        """Close the pty and remove the symlink (as pulling the USB cable)."""
        self._want_plugged = False
        self._wake()

    def plug(self) -> None:
        """A new pty behind the same symlink (as plugging the cable back in)."""
        self._want_plugged = True
        self._wake()

    def toggle_plug(self) -> None:
        self._want_plugged = not self._want_plugged
        self._wake()

    @property
    def plugged(self) -> bool:
        return self.port.is_open

    def run_in_foreground(self, duration: float | None = None) -> None:
        """Open the pty and run the device on this thread until :meth:`stop` (or ``duration``)."""
        self.port.open()
        if duration is not None:

            def stop_and_wake() -> None:
                self._stop.set()
                self._wake()

            timer = threading.Timer(duration, stop_and_wake)
            timer.daemon = True
            timer.start()
        try:
            self._run()
        finally:
            self.port.close()

    def call(self, function: Callable[[DeviceFirmware], object]) -> object:
        """Run ``function(firmware)`` between ticks (thread-safe access for tests)."""
        with self._lock:
            return function(self.firmware)

    def _wake(self) -> None:
        try:
            os.write(self._wake_write, b"x")
        except (BlockingIOError, OSError):
            pass

    # -- the loop ----------------------------------------------------------------
    def _run_guarded(self) -> None:
        try:
            self._run()
        except BaseException as error:  # reported to the owner, not lost on a thread
            self.error = error
            raise

    def _update_plug(self) -> None:
        if self._want_plugged and not self.port.is_open:
            self.port.open()
        elif not self._want_plugged and self.port.is_open:
            self.port.close()
            with self._lock:
                self.firmware.disconnect()

    def _flush(self) -> None:
        with self._lock:
            out = self.firmware.take_output()
        if self.corrupt_output is not None and out:
            out = self.corrupt_output(out)
        if self.port.is_open:
            self.port.write(out)

    def _receive(self, timeout: float) -> None:
        """Wait up to ``timeout`` for host bytes (or a wake-up) and feed them to the firmware."""
        watch = [self._wake_read] + ([self.port.master] if self.port.master is not None else [])
        try:
            readable, _, _ = select.select(watch, [], [], max(timeout, 0.0))
        except (OSError, ValueError):
            readable = []
        if self._wake_read in readable:
            try:
                os.read(self._wake_read, 4096)
            except BlockingIOError:
                pass
        data = self.port.read() if self.port.master is not None else b""
        if data:
            if self.corrupt_input is not None:
                data = self.corrupt_input(data)
            with self._lock:
                self.firmware.receive(data, time.monotonic())
        self._flush()

    def _run(self) -> None:
        firmware = self.firmware
        period = firmware.period
        self._report(time.monotonic())
        next_tick = time.monotonic() + period
        while not self._stop.is_set():
            self._update_plug()
            now = time.monotonic()
            with self._lock:
                ready = firmware.answer_ready
                waiting = firmware.awaiting_host(now)
                deadline = firmware.watchdog_deadline()
            if ready:  # host pacing: the answer is here, run its period now
                next_tick = now + period
                self._tick(now)
                continue
            if waiting:  # host pacing: wait for the answer, bounded by the watchdog
                if firmware.holding and now - self._last_report > HOLD_REPEAT_INTERVAL:
                    # Frozen after SET_STATE: repeat the sample in case its frame was lost.
                    self._report(now)
                self._receive(min(deadline - now, 0.05) if math.isfinite(deadline) else 0.05)
                with self._lock:
                    gave_up = not (
                        firmware.answer_ready or firmware.awaiting_host(time.monotonic())
                    )
                if gave_up:  # the watchdog ran out: real time from now on
                    next_tick = time.monotonic()
                continue
            remaining = next_tick - time.monotonic()
            if remaining > self.busy_wait:
                self._receive(remaining - self.busy_wait)
                continue
            if remaining > 0:
                # The last ≤ busy_wait (≤ 200 µs) spun, like a timer interrupt: the wake-up
                # latency of select() no longer delays the tick.
                while time.monotonic() < next_tick:
                    pass
            # Then the bytes that came, late ticks included: a device's receive interrupt takes
            # them as they arrive, so a simulator starved of CPU must not run the period (and
            # its watchdog check) before the commands already waiting in the pty.
            self._receive(0.0)
            now = time.monotonic()
            if now - next_tick > RESYNC_PERIODS * period:
                self.overruns += 1
                next_tick = now
            next_tick += period
            self._tick(now)

    def _tick(self, now: float) -> None:
        with self._lock:
            self.firmware.advance(now)
            self.ticks += 1
        self._report(now)

    def _report(self, now: float) -> None:
        with self._lock:
            self.firmware.report_sample()
        self._last_report = now
        self._flush()


# ---------------------------------------------------------------------------
# command line


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tirebench device-sim",
        description="Simulate the bench's microcontroller behind a pseudo-terminal "
        "(docs/hardware_protocol.md). SIGUSR1 unplugs/replugs it.",
    )
    parser.add_argument(
        "--link",
        type=Path,
        default=None,
        help=f"symlink to the pty the driver opens (default {default_link_path()})",
    )
    parser.add_argument(
        "--params", default="bench", help="bench parameter set name or YAML file (default bench)"
    )
    parser.add_argument(
        "--period", type=float, default=1e-3, help="control period [s] (default 1e-3)"
    )
    parser.add_argument(
        "--pacing",
        choices=PACINGS,
        default="realtime",
        help="realtime (like firmware) or host (waits for each answer: HIL on simulated time)",
    )
    parser.add_argument(
        "--tire-cpr", type=int, default=4096, help="tire encoder counts/rev (default 4096)"
    )
    parser.add_argument(
        "--roller-cpr", type=int, default=4096, help="roller encoder counts/rev (default 4096)"
    )
    parser.add_argument(
        "--encoder-noise", type=float, default=0.0, help="encoder angle noise [rad RMS]"
    )
    parser.add_argument(
        "--current-noise", type=float, default=0.005, help="current sensor noise [A RMS]"
    )
    parser.add_argument(
        "--current-gain",
        type=float,
        default=10.0 / 4096.0,
        help="current sensor: amperes per ADC count (12-bit ADC)",
    )
    parser.add_argument(
        "--current-offset", type=float, default=2048.0, help="current sensor: ADC code at 0 A"
    )
    parser.add_argument("--load-cell", action="store_true", help="fit a load cell (normal load)")
    parser.add_argument("--torque-sensor", action="store_true", help="fit a shaft torque sensor")
    parser.add_argument("--watchdog", type=float, default=0.05, help="initial watchdog timeout [s]")
    parser.add_argument(
        "--no-set-state", action="store_true", help="refuse SET_STATE, like real firmware"
    )
    parser.add_argument(
        "--initial",
        type=float,
        nargs=3,
        metavar=("OMEGA1", "OMEGA2", "CURRENT"),
        help="initial tire speed, roller speed [rad/s] and current [A] (default at rest)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    parser.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    parser.add_argument(
        "--rt-policy",
        choices=("other", "fifo", "rr"),
        default="",
        help="scheduling policy (default: as started; fifo/rr need root or CAP_SYS_NICE)",
    )
    parser.add_argument(
        "--rt-priority", type=int, default=None, help="priority with fifo/rr (default 20)"
    )
    parser.add_argument("--cpu", default="", help="cores to run on, e.g. 0 or 0+1")
    parser.add_argument("--mlock", action="store_true", help="lock memory (mlockall)")
    parser.add_argument(
        "--busy-wait",
        type=float,
        default=realtime.DEFAULT_BUSY_WAIT,
        help="realtime pacing: spin this long before each tick [s], 0-200e-6 "
        f"(default {realtime.DEFAULT_BUSY_WAIT:g})",
    )
    return parser


def realtime_options_from_args(args: argparse.Namespace) -> realtime.RealtimeOptions:
    """The device's real-time options (above the nodes': it stands for the firmware)."""
    priority = args.rt_priority
    if priority is None:
        priority = 20 if args.rt_policy in ("fifo", "rr") else 0
    return realtime.RealtimeOptions(
        policy=args.rt_policy,
        priority=priority,
        cpus=realtime.parse_cpus(args.cpu),
        mlock=args.mlock,
        busy_wait=args.busy_wait,
    )


def config_from_args(args: argparse.Namespace) -> DeviceConfig:
    current = AnalogSensorModel(
        LinearCalibration(args.current_gain, args.current_offset, "A"), args.current_noise, 0, 4095
    )
    return DeviceConfig(
        control_period=args.period,
        tire_encoder=EncoderModel(args.tire_cpr, args.encoder_noise),
        roller_encoder=EncoderModel(args.roller_cpr, args.encoder_noise),
        current_sensor=current,
        load_cell=default_load_cell() if args.load_cell else None,
        torque_sensor=default_torque_sensor() if args.torque_sensor else None,
        watchdog_timeout=args.watchdog,
        pacing=args.pacing,
        supports_set_state=not args.no_set_state,
        seed=args.seed,
    )


def main(argv: Sequence[str] | None = None) -> int:
    """``tirebench device-sim``: exit 0 when stopped, 2 on bad arguments."""
    args = build_parser().parse_args(argv)
    try:
        params = load_parameter_set(args.params)
        config = config_from_args(args)
        options = realtime_options_from_args(args)
    except (ParameterError, ValueError) as error:
        print(f"device-sim: {error}", file=sys.stderr)
        return 2
    simulator = DeviceSimulator(
        params,
        config,
        link_path=args.link,
        initial_state=tuple(args.initial) if args.initial else None,
    )

    simulator.busy_wait = options.busy_wait
    applied = realtime.apply(options)
    for problem in applied.problems:
        print(f"device-sim: real time: {problem}", file=sys.stderr, flush=True)

    def on_stop(signum: int, _frame: object) -> None:
        simulator._stop.set()
        simulator._wake()

    signal.signal(signal.SIGINT, on_stop)
    signal.signal(signal.SIGTERM, on_stop)
    signal.signal(signal.SIGUSR1, lambda *_: simulator.toggle_plug())
    motor_note = params.motor_note()
    print(
        f"device-sim: bench {params.name!r}, {config.pacing} pacing, period "
        f"{config.control_period * 1e3:g} ms, "
        "encoders "
        f"{config.tire_encoder.counts_per_revolution}/"
        f"{config.roller_encoder.counts_per_revolution} "
        f"counts/rev; link {simulator.link_path}"
        + ("" if motor_note is None else f"; {motor_note}"),
        flush=True,
    )
    print(
        f"device-sim: scheduling {applied.policy} {applied.priority}, CPU "
        f"{'+'.join(map(str, applied.cpus))}, memory {'locked' if applied.mlock else 'not locked'}"
        f", tick spin {options.busy_wait * 1e6:g} µs",
        flush=True,
    )
    simulator.run_in_foreground(args.duration)
    print(
        f"device-sim: stopped after {simulator.ticks} ticks ({simulator.overruns} overruns)",
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
