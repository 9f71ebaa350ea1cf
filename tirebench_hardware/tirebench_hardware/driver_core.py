"""The hardware driver's logic, without ROS: device samples → plant samples, commands → device.

:class:`DriverCore` is what the driver node wraps.  It is fed from two
threads — the link thread (:meth:`~DriverCore.on_packet`,
:meth:`~DriverCore.poll`, connection events) and the ROS executor
(:meth:`~DriverCore.on_command`, :meth:`~DriverCore.reset`, the e-stop) —
and serialises them with one lock.  It composes the driver's parts:

==========================  ==================================================
part                        what it does
==========================  ==================================================
:mod:`.device_session`      the device connected to: handshake check, request
                            sequence numbers, boots and reconnects
:mod:`.step_mapping`        device sample ↔ plant step k and bench time t_k
:mod:`.sample_estimation`   counts → ω1, ω2; plausibility; i, F_n, μ
:mod:`.command_forwarding`  which commands count, the safety rules, 0 V on timeout
==========================  ==================================================

Samples.  Each valid STATE k becomes one :class:`~.plant_sample.PlantSample`
(the node publishes it as ``PlantState``): the estimates of
:mod:`.sample_estimation` and the safety flags of the decision in force over
the period that ended at t_k, at the step and time :mod:`.step_mapping`
gives it.  A STATE that is older than the last one is dropped and counted;
gaps in the sample counter are counted as lost samples.

Connection.  After every (re)connect the held command is forgotten
(:mod:`.command_forwarding`).  Steps run on across a reconnect to the same
device boot (its sample counter kept counting); after a reboot they resume
from the wall-clock gap.

With a host-paced device the first command after a reset is awaited
without timeout; the device holds and repeats that sample, and if no
command answers it within a second the driver publishes its PlantState
again — a subscriber that had not matched yet when it was first published
would otherwise leave the run waiting for ever.

Reset (``ResetBench``).  Clears the trips, the counters and the device's
latched faults (CLEAR_FAULTS).  A device that can (simulators, Capability.SET_STATE)
is set to the requested state (SET_STATE); real hardware cannot be, so the
reset is refused unless the measured speeds are within
``reset_speed_tolerance`` of the requested ones.  The first sample the
device acknowledges as reflecting the reset becomes the requested step and
time.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from tirebench_model.parameters import BenchParameters
from tirebench_model.safety import (
    SafetyLimits,
    SafetyStatus,
    SafetySupervisor,
    default_over_current_limit,
)

from .command_forwarding import CommandForwarder
from .device_session import DeviceMismatch, DeviceSession, device_watchdog_ms
from .driver_counters import DriverCounters
from .driver_settings import REALTIME_TIMEOUT_PERIODS, DriverSettings
from .friction_estimate import FrictionSource
from .link import LinkError
from .plant_sample import PlantSample
from .protocol import (
    STOPPING_FAULTS,
    UINT32_MODULUS,
    AckPacket,
    AckResult,
    Capability,
    ClearFaultsPacket,
    Fault,
    FaultPacket,
    InfoPacket,
    Packet,
    SetStateFlags,
    SetStatePacket,
    StatePacket,
    counter_delta,
)
from .sample_estimation import SampleEstimation
from .sample_plausibility import Outcome
from .step_mapping import Rebase, StepMapping

# What the driver node, the loopback bench and the tests import from here.
__all__ = [
    "DeviceMismatch",
    "DriverCore",
    "DriverCounters",
    "DriverSettings",
    "FrictionSource",
    "PlantSample",
]

#: Host pacing: the first sample after a reset is published again when unanswered this long [s].
FIRST_SAMPLE_REPUBLISH_INTERVAL = 1.0


@dataclass
class _ResetOperation:
    """A reset sent to the device, until it acknowledges (or refuses) its last request."""

    clear_seq: int
    set_seq: int | None
    step: int
    time: float
    warm_speeds: tuple[float, float] | None
    done: threading.Event = field(default_factory=threading.Event)
    success: bool = False
    message: str = ""


class DriverCore:
    """See the module docstring.

    Args:
        params: the bench set (geometry, inertias, load model, limits).
        settings: the driver's own parameters.
        send: sends one packet to the device (raises LinkError when it is gone).
        on_event: ``on_event(kind, message)`` for the node's log and diagnostics
            (kinds ``device_fault``, ``implausible``, ``implausible_cleared``, and
            ``run_started``: a reset or autostart takes effect — called under the lock just
            before the run's first sample is returned, so the node switches its run
            identity at exactly that sample).
        clock: monotonic wall clock [s].
    """

    def __init__(
        self,
        params: BenchParameters,
        settings: DriverSettings | None = None,
        *,
        send: Callable[[Packet], None],
        on_event: Callable[[str, str], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.params = params
        self.settings = settings if settings is not None else DriverSettings()
        self._send_packet = send
        self._on_event = on_event or (lambda kind, message: None)
        self.clock = clock
        s = self.settings
        over_current = s.over_current_limit or default_over_current_limit(params.current_limit)
        self.supervisor = SafetySupervisor(
            SafetyLimits(
                supply_voltage=params.supply_voltage,
                current_limit=over_current,
                tire_speed_limit=s.tire_speed_limit,
                roller_speed_limit=s.roller_speed_limit,
                command_timeout=s.command_timeout or REALTIME_TIMEOUT_PERIODS * 1e-3,
            )
        )
        self.counters = DriverCounters()
        self.lock = threading.RLock()
        self.connected = False
        self.running = False
        self.session = DeviceSession()
        self.mapping = StepMapping()
        self.estimation = SampleEstimation(params, s, self.counters, self._on_event)
        self.commands = CommandForwarder(
            self.supervisor, self.counters, send, self.mapping.sample_of
        )
        self._reset_operation: _ResetOperation | None = None
        self.device_faults = 0
        self.device_rx_errors = 0
        self.latest_speeds = (0.0, 0.0)
        self._last_published: PlantSample | None = None
        self._first_sample_time = -math.inf

    # -- what the node and the link thread read ----------------------------------------
    @property
    def info(self) -> InfoPacket | None:
        """The connected (or last connected) device's INFO."""
        return self.session.info

    @property
    def period(self) -> float:
        """The device's control period T [s]."""
        return self.session.period

    @property
    def host_paced(self) -> bool:
        return self.session.host_paced

    @property
    def last_step(self) -> int | None:
        """The latest published plant step (None: none since the reset)."""
        return self.commands.last_step

    @property
    def awaiting_first_command(self) -> bool:
        return self.commands.awaiting_first_command

    @property
    def last_status(self) -> SafetyStatus:
        """The supervisor's decision last sent to the device."""
        return self.commands.last_status

    @property
    def warmup_samples(self) -> int:
        """Samples the speed estimators need to settle from a cold start."""
        return self.estimation.warmup_samples

    @property
    def sample_rate_ratio(self) -> float:
        """The device's counter advance over host time in the last window, in declared periods
        (1 = as declared; NaN before a window has passed or with a host-paced device)."""
        return self.estimation.rate_monitor.last_ratio

    # -- session -------------------------------------------------------------------
    def next_request_seq(self) -> int:
        with self.lock:
            return self.session.next_request_seq()

    def session_watchdog_ms(self, info: InfoPacket) -> int:
        """Check the device against the settings; the watchdog timeout to CONFIGURE [ms].

        Raises:
            DeviceMismatch: another encoder resolution than configured, or no period.
        """
        return device_watchdog_ms(self.settings, info)

    def on_connected(self, info: InfoPacket) -> None:
        """The handshake succeeded: estimators for this device, 0 V until commanded afresh."""
        with self.lock:
            session = self.session
            session.begin(info)
            self.mapping.period = session.period
            self.commands.on_connected(
                session.host_paced,
                self.settings.command_timeout_for(session.period, session.host_paced),
            )
            self.estimation.configure(info, session.period)
            if self.running:
                session.resume_pending = True
                self.estimation.warmup_remaining = self.warmup_samples
                self.counters.reconnects += 1
            elif self.settings.autostart:
                # Step 0 once the estimators have settled on the samples before it.
                self.mapping.rebase = Rebase(
                    (info.sample + self.warmup_samples) % UINT32_MODULUS, 0, 0.0, None
                )
                self.running = True
            self.connected = True

    def on_disconnected(self) -> None:
        with self.lock:
            self.connected = False
            self.commands.on_disconnected()
            operation = self._reset_operation
            if operation is not None:
                self._reset_operation = None
                operation.message = "reset failed: the device disconnected"
                operation.done.set()

    # -- device packets ------------------------------------------------------------
    def on_packet(self, packet: Packet, now: float | None = None) -> PlantSample | None:
        """Handle one packet from the device; a sample to publish, or None."""
        now = self.clock() if now is None else now
        with self.lock:
            if isinstance(packet, StatePacket):
                return self._on_state(packet, now)
            if isinstance(packet, AckPacket):
                self._on_ack(packet)
            elif isinstance(packet, FaultPacket):
                self.counters.device_fault_events += 1
                self._on_event(
                    "device_fault",
                    f"device raised {Fault(packet.raised)!r} at sample "
                    f"{packet.sample}; latched: {Fault(packet.faults)!r}",
                )
        return None

    def _on_state(self, packet: StatePacket, now: float) -> PlantSample | None:
        """One STATE: checked, estimated, mapped to its step; the sample to publish, or None."""
        if not self.connected:
            return None
        self.counters.samples_received += 1
        session, estimation = self.session, self.estimation
        resuming = session.resume_pending
        first = resuming or session.last_sample is None
        samples = 1
        if not first:
            assert session.last_sample is not None  # first covers None
            samples = counter_delta(packet.sample, session.last_sample)
            if samples <= 0:
                return self._repeated_or_old(samples, now)
        rebasing = self.mapping.rebase_due(packet.sample)
        # A reset that set the state (SET_STATE) jumps the speeds: no rate to compare with.
        judgement = estimation.judge(packet, samples, first or rebasing, now, session.host_paced)
        if judgement.outcome is Outcome.REJECT:
            return None
        if not first:
            self.counters.lost_samples += samples - 1
        self._note_device_faults(packet)
        estimation.update(judgement, samples, first)
        if resuming:
            self._resume(packet, now)
        session.accepted(packet.sample, now)
        if rebasing:
            self._apply_rebase(judgement.counts)
        settling = estimation.settle()
        self.latest_speeds = estimation.speeds
        if not self.running or self.mapping.rebase is not None:
            return None  # not started, or a sample from before the reset took effect
        if estimation.warming_up():
            self.counters.warmup_samples += 1
            return None
        if settling:
            self.counters.reinitialising_samples += 1
        return self._publish(packet, now, settling)

    def _repeated_or_old(self, samples: int, now: float) -> PlantSample | None:
        """A STATE not newer than the last accepted one (``samples`` ≤ 0 periods after it)."""
        if samples == 0 and self._first_sample_unanswered(now):
            # A host-paced device repeats the sample it holds after a reset; if its PlantState
            # found no subscriber (a node not matched yet), nothing would ever answer it.
            self.counters.republished_samples += 1
            self._first_sample_time = now
            return self._last_published
        self.counters.out_of_order_samples += 1
        return None

    def _note_device_faults(self, packet: StatePacket) -> None:
        """The device's latched faults and receive errors; newly raised faults are reported."""
        new_faults = packet.faults & ~self.device_faults
        self.device_faults = packet.faults
        self.device_rx_errors = packet.rx_errors
        if new_faults:
            self._on_event(
                "device_fault",
                f"device reports {Fault(new_faults)!r} (latched {Fault(packet.faults)!r})",
            )

    def _publish(self, packet: StatePacket, now: float, settling: bool) -> PlantSample:
        """The sample of this STATE, at its step: measured, checked by the safety rules."""
        tire_speed, roller_speed = self.latest_speeds
        measured = self.estimation.measure(packet, roller_speed)
        supervisor = self.supervisor
        supervisor.check_measurements(measured.current, tire_speed, roller_speed)
        step = self.mapping.step_of(packet.sample)
        commands = self.commands
        sample = PlantSample(
            step=step,
            time=self.mapping.time_of(step),
            sample=packet.sample,
            tire_speed=tire_speed,
            roller_speed=roller_speed,
            current=measured.current,
            applied_voltage=float(packet.applied_voltage),
            status=commands.last_status,
            emergency_stop_latched=supervisor.emergency_stop_latched,
            over_current_tripped=supervisor.over_current_tripped
            or bool(packet.faults & Fault.OVER_CURRENT),
            over_speed_tripped=supervisor.over_speed_tripped,
            counters=dataclasses.replace(supervisor.counters),
            friction_coefficient=measured.friction_coefficient,
            friction_source=measured.friction_source,
            normal_load=measured.normal_load,
            device_faults=packet.faults,
            speed_estimate_reinitialising=settling,
            sample_rate_implausible=self.estimation.rate_monitor.implausible,
        )
        commands.published(step)
        self.counters.samples_published += 1
        if commands.awaiting_first_command:
            self._last_published = sample
            self._first_sample_time = now
        return sample

    def _first_sample_unanswered(self, now: float) -> bool:
        return (
            self.session.host_paced
            and self.commands.awaiting_first_command
            and self._last_published is not None
            and self._last_published.sample == self.session.last_sample
            and now - self._first_sample_time >= FIRST_SAMPLE_REPUBLISH_INTERVAL
        )

    def _apply_rebase(self, counts: tuple[int, int]) -> None:
        """The reset (or autostart) takes effect at this sample: it maps to the requested step."""
        rebase = self.mapping.apply_rebase()
        self.commands.restart_at(rebase.step)
        self._on_event("run_started", f"run starts at step {rebase.step}, t = {rebase.time} s")
        if rebase.warm_speeds is not None:
            # The device jumped to the requested speeds (SET_STATE): start the filters there.
            self.estimation.warm_start(counts, rebase.warm_speeds)

    def _resume(self, packet: StatePacket, now: float) -> None:
        """First sample after a reconnect during a run.

        Same device boot: its sample counter kept counting, the step mapping
        holds.  After a reboot the counter restarted: the steps go on from
        the wall-clock length of the gap.  Either way only commands answering
        steps published from now on count (0 V until commanded afresh).
        """
        session = self.session
        session.resume_pending = False
        last_step = self.commands.last_step
        if session.last_sample is None and last_step is not None:  # rebooted
            self.mapping.continue_after_reboot(
                packet.sample, last_step, now - session.last_sample_wall
            )
        self.commands.await_fresh()

    # -- commands ------------------------------------------------------------------
    def on_command(self, step: int, voltage: float, now: float | None = None) -> bool:
        """A ``MotorCommand``: forwarded through the safety rules (True) or ignored and counted."""
        now = self.clock() if now is None else now
        with self.lock:
            return self.commands.on_command(step, voltage, now, self.connected and self.running)

    def poll(self, now: float | None = None, sample_arrived: bool = False) -> None:
        """Timeouts and changed decisions: answer with 0 V when no command is fresh
        (:mod:`.command_forwarding`)."""
        now = self.clock() if now is None else now
        with self.lock:
            self.commands.poll(now, sample_arrived, self.connected and self.running)

    def stop_motor(self) -> None:
        """Command 0 V now (the driver is exiting): answers the latest sample, bypassing nothing."""
        with self.lock:
            if not self.connected:
                return
            self.commands.stop_motor(self.mapping.base_step, self.clock())

    def set_emergency_stop(self, engage: bool) -> None:
        with self.lock:
            self.supervisor.set_emergency_stop(engage)
        self.poll()

    # -- reset -----------------------------------------------------------------------
    def reset(
        self,
        *,
        tire_speed: float,
        roller_speed: float,
        current: float,
        steady: bool,
        step: int,
        time_: float,
        timeout: float = 2.0,
    ) -> tuple[bool, str]:
        """Reset the bench for a run starting at ``step``, ``time_`` (module docstring)."""
        values = (tire_speed, roller_speed, current, time_)
        if not all(math.isfinite(v) for v in values):
            return False, f"reset refused: non-finite value in {values}"
        with self.lock:
            refusal = self._reset_refusal(tire_speed, roller_speed)
            if refusal is not None:
                return False, refusal
            assert self.info is not None  # a refusal otherwise
            settable = bool(self.info.capabilities & Capability.SET_STATE)
            operation = _ResetOperation(
                clear_seq=self.next_request_seq(),
                set_seq=self.next_request_seq() if settable else None,
                step=step,
                time=time_,
                warm_speeds=(tire_speed, roller_speed) if settable else None,
            )
            self._reset_operation = operation
        try:
            self._send_packet(ClearFaultsPacket(operation.clear_seq, int(STOPPING_FAULTS)))
            if operation.set_seq is not None:
                flags = SetStateFlags.FRICTION_AT_STEADY_STATE if steady else SetStateFlags(0)
                self._send_packet(
                    SetStatePacket(operation.set_seq, tire_speed, roller_speed, current, int(flags))
                )
        except LinkError as error:
            with self.lock:
                self._reset_operation = None
            return False, f"reset failed: {error}"
        if not operation.done.wait(timeout):
            with self.lock:
                if self._reset_operation is operation:
                    self._reset_operation = None
            return False, f"reset failed: the device did not acknowledge within {timeout} s"
        return operation.success, operation.message

    def _reset_refusal(self, tire_speed: float, roller_speed: float) -> str | None:
        """Why a reset to ω1 = ``tire_speed``, ω2 = ``roller_speed`` [rad/s] cannot be made now."""
        if not self.connected or self.info is None:
            return "reset refused: the device is not connected"
        if self._reset_operation is not None:
            return "reset refused: another reset is in progress"
        if self.info.capabilities & Capability.SET_STATE:
            return None
        measured = self.latest_speeds
        off = max(abs(measured[0] - tire_speed), abs(measured[1] - roller_speed))
        if off > self.settings.reset_speed_tolerance:
            return (
                "reset refused: this device cannot be set to a state (no SET_STATE) and "
                "the bench "
                f"runs at omega1 = {measured[0]:.3f}, omega2 = {measured[1]:.3f} rad/s, "
                "not the "
                f"requested {tire_speed:.3f}, {roller_speed:.3f} rad/s (tolerance "
                f"{self.settings.reset_speed_tolerance} rad/s): bring the bench there first"
            )
        return None

    def _on_ack(self, ack: AckPacket) -> None:
        operation = self._reset_operation
        if operation is None:
            return
        final_seq = operation.set_seq if operation.set_seq is not None else operation.clear_seq
        if ack.seq not in (operation.clear_seq, operation.set_seq):
            return
        if ack.result != AckResult.OK:
            self._reset_operation = None
            operation.message = (
                f"reset failed: the device answered {AckResult(ack.result).name} to seq {ack.seq}"
            )
            operation.done.set()
            return
        if ack.seq != final_seq:
            return
        self._reset_operation = None
        self.commands.restart_run()
        self.mapping.rebase = Rebase(
            ack.sample, operation.step, operation.time, operation.warm_speeds
        )
        self.estimation.restart_run()
        self.running = True
        self._last_published = None
        operation.success = True
        operation.message = (
            f"bench reset at step {operation.step}, t = {operation.time} s from device sample "
            f"{ack.sample}: "
            + (
                "state set by the device simulator"
                if operation.warm_speeds
                else "trips and faults cleared (hardware: state as measured)"
            )
        )
        operation.done.set()
