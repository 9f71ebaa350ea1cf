"""The hardware driver's logic, without ROS: device samples → plant samples, commands → device.

:class:`DriverCore` is what the driver node wraps.  It is fed from two
threads — the link thread (:meth:`~DriverCore.on_packet`,
:meth:`~DriverCore.poll`, connection events) and the ROS executor
(:meth:`~DriverCore.on_command`, :meth:`~DriverCore.reset`, the e-stop) —
and serialises them with one lock.

Samples.  Each valid STATE k becomes one :class:`PlantSample` (the node
publishes it as ``PlantState``): speeds from the encoder counts through the
velocity estimators, the current through its calibration, μ measured or
estimated (:mod:`.friction_estimate`), and the safety flags of the decision
in force over the period that ended at t_k.  The plant step of sample k is
``base_step + (k − base_sample)`` and its bench time
``base_time + (step − base_step)·T``, as the simulated plant counts.  A
STATE that is older than the last one is dropped and counted; gaps in the
sample counter are counted as lost samples.

Plausibility (:mod:`.sample_plausibility`).  The encoder counts of each
STATE must be ones the bench could have produced: a count implying a speed
change beyond what its inertias and largest torques allow in the sample
interval (docs/model.md §2), or a speed beyond 4× the over-speed limits, is
rejected, logged (once per episode) and counted (``implausible_samples``).
A persistent jump of an encoder's reference is re-referenced
(``encoder_rereferences``); a gap of more than ``STALL_PERIODS`` periods
restarts the estimators (``estimator_restarts``).  Either way the published
samples carry ``speed_estimate_reinitialising`` until the estimators have
settled (:attr:`DriverCore.warmup_samples`), instead of a transient.  A
real-time device whose counter runs far faster than its declared period
sets ``sample_rate_implausible`` and is counted (``sample_rate_faults``).

Commands.  The safety rules are the plant's (:class:`~tirebench_model.safety.SafetySupervisor`):
a ``MotorCommand`` answering a published step is passed through the
supervisor and the voltage it decides is sent to the device as a COMMAND
answering that sample.  A command for a step not (yet) published, for a
step before the last reset or reconnect, or not newer than the last one
answered is ignored and counted.  When no valid command is fresh
(``command_timeout``), the driver itself answers with 0 V and counts the
step as timed out — so the device's watchdog only trips when the driver
itself stops.  E-stop and trips reach the device at once.

Connection.  After every (re)connect the held command is forgotten: 0 V
until a command answers a step published after the reconnect.  Steps run
on across a reconnect to the same device boot (its sample counter kept
counting); after a reboot they resume from the wall-clock gap.

With a host-paced device the first command after a reset is awaited
without timeout (as the simulated plant does in lockstep); the device holds
and repeats that sample, and if no command answers it within a second the
driver publishes its PlantState again — a subscriber that had not matched
yet when it was first published would otherwise leave the run waiting for
ever.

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

from tirebench_model.bench_sample import NOT_IN_MESSAGE, BenchSample
from tirebench_model.calibration import LinearCalibration
from tirebench_model.parameters import BenchParameters
from tirebench_model.safety import (
    SafetyLimits,
    SafetyStatus,
    SafetySupervisor,
    default_over_current_limit,
)
from tirebench_model.velocity_estimator import (
    VELOCITY_ESTIMATORS,
    VelocityEstimator,
    make_velocity_estimator,
)

from .friction_estimate import FrictionSource, friction_from_roller, friction_from_shaft_torque
from .link import LinkError
from .protocol import (
    STOPPING_FAULTS,
    UINT32_MODULUS,
    AckPacket,
    AckResult,
    Capability,
    ClearFaultsPacket,
    CommandMode,
    CommandPacket,
    Fault,
    FaultPacket,
    InfoPacket,
    Packet,
    SetStateFlags,
    SetStatePacket,
    StatePacket,
    Status,
    counter_delta,
)
from .sample_plausibility import (
    Judgement,
    Outcome,
    SamplePlausibility,
    SampleRateMonitor,
    ShaftLimits,
    acceleration_bounds,
)

#: Counts implying more than this multiple of the over-speed limit are a corrupt sample.
PLAUSIBLE_SPEED_FACTOR = 4.0
#: Host pacing: the first sample after a reset is published again when unanswered this long [s].
FIRST_SAMPLE_REPUBLISH_INTERVAL = 1.0
# : Lockstep-like default command timeout with a host-paced device (the plant's lockstep default)
# [s].
HOST_PACED_COMMAND_TIMEOUT = 0.5
#: Default command timeout of a real-time device, in control periods (the plant's realtime default).
REALTIME_TIMEOUT_PERIODS = 5
WATCHDOG_LIMITS = (0.005, 10.0)


class DeviceMismatch(LinkError):
    """The device is not the one configured (encoder resolution, period)."""


@dataclass(frozen=True)
class DriverSettings:
    """The driver node's own parameters (besides the bench set).

    Attributes:
        command_timeout: a command older than this no longer counts [s];
            0 = 5 periods for a real-time device, 0.5 s for a host-paced one.
        device_watchdog_timeout: the device's watchdog [s], configured at
            every connect; 0 = max(50 ms, 2 × command_timeout).
        velocity_estimator: ``kalman`` or ``difference``.
        velocity_bandwidth: ω_b of the Kalman speed estimator [rad/s].
        difference_window: n of the difference estimator [periods].
        acceleration_bandwidth: ω_b of the slower filters whose
            accelerations feed the μ estimate [rad/s].
        tire_counts_per_revolution, roller_counts_per_revolution: encoder
            resolution; 0 = what the device reports (otherwise a device
            reporting another resolution is refused).
        current_calibration, load_calibration, torque_calibration: raw → SI.
        over_current_limit: trip level [A]; 0 = 1.2 × the set's current_limit.
        tire_speed_limit, roller_speed_limit: over-speed trips [rad/s].
        reset_speed_tolerance: largest |measured − requested| speed for a
            reset on hardware that cannot be set [rad/s].
        encoder_angle_noise: the encoders' angle noise [rad RMS] the plausibility
            check allows for (0: quantisation only; :mod:`.sample_plausibility`).
        autostart: publish from the first connection (step 0, t = 0) without a reset.
    """

    command_timeout: float = 0.0
    device_watchdog_timeout: float = 0.0
    velocity_estimator: str = "kalman"
    velocity_bandwidth: float = 150.0
    difference_window: int = 8
    acceleration_bandwidth: float = 20.0
    tire_counts_per_revolution: int = 0
    roller_counts_per_revolution: int = 0
    current_calibration: LinearCalibration = LinearCalibration(10.0 / 4096.0, 2048.0, "A")
    load_calibration: LinearCalibration = LinearCalibration(1e-3, 0.0, "N")
    torque_calibration: LinearCalibration = LinearCalibration(1e-5, 0.0, "N·m")
    over_current_limit: float = 0.0
    tire_speed_limit: float = 200.0
    roller_speed_limit: float = 70.0
    reset_speed_tolerance: float = 0.5
    encoder_angle_noise: float = 0.0
    autostart: bool = False

    def problems(self) -> list[str]:
        found = []

        def check(name: str, ok: bool, allowed: str) -> None:
            if not ok:
                found.append(f"'{name}' = {getattr(self, name)!r}: allowed {allowed}")

        finite = math.isfinite
        check(
            "command_timeout",
            finite(self.command_timeout) and 0.0 <= self.command_timeout <= 10.0,
            "0 (auto) or a timeout in (0, 10] s",
        )
        check(
            "device_watchdog_timeout",
            finite(self.device_watchdog_timeout)
            and (
                self.device_watchdog_timeout == 0.0
                or WATCHDOG_LIMITS[0] <= self.device_watchdog_timeout <= WATCHDOG_LIMITS[1]
            ),
            f"0 (auto) or [{WATCHDOG_LIMITS[0]}, {WATCHDOG_LIMITS[1]}] s",
        )
        check(
            "velocity_estimator",
            self.velocity_estimator in VELOCITY_ESTIMATORS,
            f"one of {VELOCITY_ESTIMATORS}",
        )
        check(
            "velocity_bandwidth",
            finite(self.velocity_bandwidth) and self.velocity_bandwidth > 0,
            "a bandwidth > 0 rad/s (at most 2/T)",
        )
        check(
            "difference_window",
            isinstance(self.difference_window, int) and 1 <= self.difference_window <= 100_000,
            "an integer number of periods in [1, 100000]",
        )
        check(
            "acceleration_bandwidth",
            finite(self.acceleration_bandwidth) and self.acceleration_bandwidth > 0,
            "a bandwidth > 0 rad/s (at most 2/T)",
        )
        for name in ("tire_counts_per_revolution", "roller_counts_per_revolution"):
            value = getattr(self, name)
            check(
                name,
                isinstance(value, int) and 0 <= value <= 1 << 31,
                "0 (the device's) or counts in [1, 2^31]",
            )
        check(
            "over_current_limit",
            finite(self.over_current_limit) and self.over_current_limit >= 0,
            "0 (1.2 x current_limit) or a current > 0 A",
        )
        for name in ("tire_speed_limit", "roller_speed_limit"):
            check(
                name, finite(getattr(self, name)) and getattr(self, name) > 0, "a speed > 0 rad/s"
            )
        check(
            "reset_speed_tolerance",
            finite(self.reset_speed_tolerance) and self.reset_speed_tolerance >= 0,
            "a speed >= 0 rad/s",
        )
        check(
            "encoder_angle_noise",
            finite(self.encoder_angle_noise) and 0.0 <= self.encoder_angle_noise <= 1.0,
            "an angle noise in [0, 1] rad RMS",
        )
        if (
            finite(self.command_timeout)
            and finite(self.device_watchdog_timeout)
            and self.command_timeout > 0
            and self.device_watchdog_timeout > 0
            and self.device_watchdog_timeout <= self.command_timeout
        ):
            found.append(
                f"'device_watchdog_timeout' = {self.device_watchdog_timeout} s must exceed "
                f"'command_timeout' = {self.command_timeout} s (the driver answers 0 V itself "
                "first)"
            )
        return found

    def __post_init__(self) -> None:
        found = self.problems()
        if found:
            raise ValueError("invalid driver settings:\n  " + "\n  ".join(found))


@dataclass(frozen=True, kw_only=True, slots=True)
class PlantSample(BenchSample):
    """One hardware sample: the :class:`~tirebench_model.bench_sample.BenchSample` every plant
    publishes (docs/model.md symbols; SI units), with what only the device has.

    The bench fields as the hardware fills them: ω1, ω2 are encoder estimates;
    ``applied_voltage`` what the device applied over the period ending at t_k; the two
    trips include the device's own OVER_CURRENT fault; μ is estimated or measured
    (``friction_source``); F_n measured (load cell) or the set's.

    Attributes:
        sample: the device's sample counter (mod 2³²).
        device_faults: the device's latched :class:`~.protocol.Fault` bits.
    """

    sample: int = field(metadata=NOT_IN_MESSAGE)
    device_faults: int = field(metadata=NOT_IN_MESSAGE)

    @property
    def command_timeout(self) -> bool:
        """No valid command was fresh (host timeout) or the device's watchdog has stopped the
        motor."""
        return self.status.command_timeout or bool(self.device_faults & Fault.WATCHDOG)


@dataclass
class DriverCounters:
    samples_received: int = 0
    samples_published: int = 0
    lost_samples: int = 0  # gaps in the sample counter (frames lost or rejected)
    out_of_order_samples: int = 0  # a sample counter not newer than the last
    republished_samples: int = 0  # the first sample after a reset, unanswered, published again
    implausible_samples: int = 0  # counts the bench cannot have produced (sample_plausibility)
    encoder_rereferences: int = 0  # persistent jumps of an encoder's reference, re-referenced
    estimator_restarts: int = 0  # gaps of more than STALL_PERIODS: the estimators restarted
    reinitialising_samples: int = 0  # published with speed_estimate_reinitialising
    sample_rate_faults: int = 0  # the device's counter ran far faster than declared (episodes)
    warmup_samples: int = 0  # not published while the estimators settle after a reconnect
    commands_forwarded: int = 0
    ignored_commands: int = 0  # not running or not connected
    stale_commands: int = 0  # for a step before the last reset/reconnect, or already answered
    unexpected_commands: int = 0  # for a step not published yet
    late_commands: int = 0  # answered an older step than the last published
    send_failures: int = 0
    device_fault_events: int = 0
    reconnects: int = 0


@dataclass
class _Rebase:
    from_sample: int
    step: int
    time: float
    warm_speeds: tuple[float, float] | None


@dataclass
class _ResetOperation:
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
            (kind ``device_fault``).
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
        self.info: InfoPacket | None = None
        self.connected = False
        self.running = False
        self.period = 1e-3
        self.host_paced = False
        self._command_seq = 0
        self._request_seq = 0
        self._estimators: dict[str, VelocityEstimator] = {}
        self._last_sample: int | None = None
        self._last_sample_wall = -math.inf
        self._boot_id: int | None = None
        self._base_sample = 0
        self._base_step = 0
        self._base_time = 0.0
        self._rebase: _Rebase | None = None
        self._reset_operation: _ResetOperation | None = None
        self._resume_pending = False
        self._fresh_pending = False
        self._warmup_remaining = 0
        self.last_step: int | None = None
        self._pending_step: int | None = None
        self._last_answered_step: int | None = None
        self._fresh_from_step = 0
        self.awaiting_first_command = False
        self.last_status = SafetyStatus()
        self._last_sent_voltage: float | None = None
        self.device_faults = 0
        self.device_rx_errors = 0
        self.latest_speeds = (0.0, 0.0)
        self._last_published: PlantSample | None = None
        self._first_sample_time = -math.inf
        self._plausibility: SamplePlausibility | None = None
        self._rate_monitor = SampleRateMonitor(self.period)
        self._rejecting = False  # inside a run of rejected samples (logged once)
        self._settling_remaining = 0  # samples flagged speed_estimate_reinitialising still

    # -- session -------------------------------------------------------------------
    def next_request_seq(self) -> int:
        with self.lock:
            self._request_seq = (self._request_seq + 1) % UINT32_MODULUS
            return self._request_seq

    def session_watchdog_ms(self, info: InfoPacket) -> int:
        """Check the device against the settings; the watchdog timeout to CONFIGURE [ms].

        Raises:
            DeviceMismatch: another encoder resolution than configured, or no period.
        """
        s = self.settings
        problems = []
        for name, reported in (
            ("tire_counts_per_revolution", info.tire_counts_per_revolution),
            ("roller_counts_per_revolution", info.roller_counts_per_revolution),
        ):
            wanted = getattr(s, name)
            if reported < 1:
                problems.append(f"device reports {name} = {reported}")
            elif wanted and wanted != reported:
                problems.append(f"'{name}' is {wanted} but the device reports {reported}")
        if not 100 <= info.control_period_us <= 100_000:
            problems.append(
                f"device control period {info.control_period_us} µs is outside [100, 100000] µs"
            )
        if problems:
            raise DeviceMismatch("refusing the device: " + "; ".join(problems))
        period = info.control_period_us * 1e-6
        host_paced = bool(info.capabilities & Capability.HOST_PACED)
        timeout = self._command_timeout(period, host_paced)
        watchdog = s.device_watchdog_timeout or max(0.05, 2.0 * timeout)
        watchdog = min(max(watchdog, WATCHDOG_LIMITS[0]), WATCHDOG_LIMITS[1])
        if watchdog <= timeout:
            raise DeviceMismatch(
                f"device watchdog {watchdog} s must exceed the command timeout {timeout} s"
            )
        return round(watchdog * 1e3)

    def _command_timeout(self, period: float, host_paced: bool) -> float:
        if self.settings.command_timeout:
            return self.settings.command_timeout
        return HOST_PACED_COMMAND_TIMEOUT if host_paced else REALTIME_TIMEOUT_PERIODS * period

    def _make_estimators(self, info: InfoPacket) -> None:
        s, period = self.settings, self.period
        tire, roller = info.tire_counts_per_revolution, info.roller_counts_per_revolution
        bandwidth, window = s.velocity_bandwidth, s.difference_window
        self._estimators = {
            "tire": make_velocity_estimator(
                s.velocity_estimator, tire, period, bandwidth=bandwidth, window=window
            ),
            "roller": make_velocity_estimator(
                s.velocity_estimator, roller, period, bandwidth=bandwidth, window=window
            ),
            "tire_slow": make_velocity_estimator(
                "kalman", tire, period, bandwidth=s.acceleration_bandwidth
            ),
            "roller_slow": make_velocity_estimator(
                "kalman", roller, period, bandwidth=s.acceleration_bandwidth
            ),
        }

    def _make_plausibility(self, info: InfoPacket) -> None:
        s, period = self.settings, self.period
        tire_cap = PLAUSIBLE_SPEED_FACTOR * s.tire_speed_limit
        roller_cap = PLAUSIBLE_SPEED_FACTOR * s.roller_speed_limit
        bounds = acceleration_bounds(self.params, tire_cap, roller_cap)
        self._plausibility = SamplePlausibility(
            ShaftLimits(
                info.tire_counts_per_revolution,
                period,
                bounds.tire,
                tire_cap,
                s.encoder_angle_noise,
            ),
            ShaftLimits(
                info.roller_counts_per_revolution,
                period,
                bounds.roller,
                roller_cap,
                s.encoder_angle_noise,
            ),
        )
        self._rate_monitor = SampleRateMonitor(period)
        self._rejecting = False
        self._settling_remaining = 0

    @property
    def sample_rate_ratio(self) -> float:
        """The device's counter advance over host time in the last window, in declared periods
        (1 = as declared; NaN before a window has passed or with a host-paced device)."""
        return self._rate_monitor.last_ratio

    @property
    def warmup_samples(self) -> int:
        """Samples the speed estimators need to settle from a cold start.

        The start speed is one count difference (within a count per period of
        the truth); the Kalman filter then needs ≈ 10/ω_b to forget it, the
        difference its window.
        """
        s = self.settings
        if s.velocity_estimator == "kalman":
            return math.ceil(10.0 / (s.velocity_bandwidth * self.period))
        return s.difference_window + 1

    def on_connected(self, info: InfoPacket) -> None:
        """The handshake succeeded: estimators for this device, 0 V until commanded afresh."""
        with self.lock:
            self.info = info
            self.period = info.control_period_us * 1e-6
            self.host_paced = bool(info.capabilities & Capability.HOST_PACED)
            self.supervisor.limits = dataclasses.replace(
                self.supervisor.limits,
                command_timeout=self._command_timeout(self.period, self.host_paced),
            )
            self._make_estimators(info)
            self._make_plausibility(info)
            self.supervisor.forget_command()
            self._command_seq = 0  # HELLO started a new session on the device
            self._pending_step = None
            self._last_sent_voltage = None
            self.awaiting_first_command = False
            same_boot = self._boot_id == info.boot_id
            self._boot_id = info.boot_id
            if not same_boot:
                self._last_sample = None
            if self.running:
                self._resume_pending = True
                self._warmup_remaining = self.warmup_samples
                self.counters.reconnects += 1
            elif self.settings.autostart:
                # Step 0 once the estimators have settled on the samples before it.
                self._rebase = _Rebase(
                    (info.sample + self.warmup_samples) % UINT32_MODULUS, 0, 0.0, None
                )
                self.running = True
            self.connected = True

    def on_disconnected(self) -> None:
        with self.lock:
            self.connected = False
            self.supervisor.forget_command()
            self._pending_step = None
            self._last_sent_voltage = None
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

    def _judge(self, packet: StatePacket, samples: int, restart: bool, now: float) -> Judgement:
        """The plausibility check of this sample's counts, logging and counting what it found."""
        plausibility = self._plausibility
        assert plausibility is not None  # made at connect, before any sample
        if not self.host_paced and self._rate_monitor.observe(packet.sample, now):
            monitor = self._rate_monitor
            if monitor.implausible:
                self.counters.sample_rate_faults += 1
                self._on_event(
                    "implausible",
                    f"device sample rate implausible: its counter advanced {monitor.last_ratio:.3g}"
                    f" x faster than its declared period {self.period * 1e3:g} ms over "
                    f"{monitor.window:g} s; speeds flagged sample_rate_implausible",
                )
            else:
                self._on_event(
                    "implausible_cleared",
                    f"device sample rate plausible again ({monitor.last_ratio:.3g} x declared)",
                )
        if restart:
            plausibility.restart()
        judgement = plausibility.check(packet.tire_count, packet.roller_count, samples)
        outcome = judgement.outcome
        if outcome is Outcome.REJECT:
            self.counters.implausible_samples += 1
            if not self._rejecting:
                self._rejecting = True
                self._on_event(
                    "implausible",
                    f"implausible sample {packet.sample} rejected: {judgement.reason}",
                )
            return judgement
        self._rejecting = False
        if outcome is Outcome.REREFERENCE or outcome is Outcome.RESTART:
            if outcome is Outcome.REREFERENCE:
                self.counters.encoder_rereferences += 1
            else:
                self.counters.estimator_restarts += 1
            self._settling_remaining = self.warmup_samples
            self._on_event(
                "implausible",
                f"sample {packet.sample}: {judgement.reason}; published speeds flagged "
                f"speed_estimate_reinitialising for {self._settling_remaining} samples",
            )
        return judgement

    def _on_state(self, packet: StatePacket, now: float) -> PlantSample | None:
        if not self.connected:
            return None
        self.counters.samples_received += 1
        resuming = self._resume_pending
        first = resuming or self._last_sample is None
        samples = 1
        if not first:
            assert self._last_sample is not None  # first covers None
            samples = counter_delta(packet.sample, self._last_sample)
            if samples == 0 and self._first_sample_unanswered(now):
                # A host-paced device repeats the sample it holds after a reset; if its PlantState
                # found no subscriber (a node not matched yet), nothing would ever answer it.
                self.counters.republished_samples += 1
                self._first_sample_time = now
                return self._last_published
            if samples <= 0:
                self.counters.out_of_order_samples += 1
                return None
        rebase = self._rebase
        rebasing = rebase is not None and counter_delta(packet.sample, rebase.from_sample) >= 0
        # A reset that set the state (SET_STATE) jumps the speeds: no rate to compare with.
        judgement = self._judge(packet, samples, first or rebasing, now)
        if judgement.outcome is Outcome.REJECT:
            return None
        if not first:
            self.counters.lost_samples += samples - 1
        new_faults = packet.faults & ~self.device_faults
        self.device_faults = packet.faults
        self.device_rx_errors = packet.rx_errors
        if new_faults:
            self._on_event(
                "device_fault",
                f"device reports {Fault(new_faults)!r} (latched {Fault(packet.faults)!r})",
            )
        tire_count, roller_count = judgement.counts
        restart = judgement.outcome is Outcome.RESTART
        tire_rate, roller_rate = judgement.start_rates
        for name, count, rate in (
            ("tire", tire_count, tire_rate),
            ("roller", roller_count, roller_rate),
            ("tire_slow", tire_count, tire_rate),
            ("roller_slow", roller_count, roller_rate),
        ):
            estimator = self._estimators[name]
            if first or not estimator.initialised:
                estimator.reset(count)
            elif restart:
                # The gap's mean speed to start from (counts/period → rad/s); None: unknown.
                estimator.reset(
                    count,
                    None
                    if rate is None
                    else rate * 2.0 * math.pi / (estimator.counts_per_revolution * self.period),
                )
            else:
                estimator.update(count, samples)
        if resuming:
            self._resume(packet, now)
        self._last_sample = packet.sample
        self._last_sample_wall = now
        if rebasing:
            assert rebase is not None
            self._apply_rebase(rebase, packet, judgement.counts)
        settling = self._settling_remaining > 0
        if settling:
            self._settling_remaining -= 1
        estimators = self._estimators
        tire_speed, roller_speed = estimators["tire"].speed, estimators["roller"].speed
        self.latest_speeds = (tire_speed, roller_speed)
        if not self.running or self._rebase is not None:
            return None  # not started, or a sample from before the reset took effect
        if self._warmup_remaining > 0:
            self._warmup_remaining -= 1
            self.counters.warmup_samples += 1
            return None
        if settling:
            self.counters.reinitialising_samples += 1

        s, p = self.settings, self.params
        current = float(s.current_calibration.to_value(packet.current_raw))
        load_valid = bool(packet.status & Status.LOAD_VALID)
        torque_valid = bool(packet.status & Status.TORQUE_VALID)
        normal_load = (
            float(s.load_calibration.to_value(packet.normal_load_raw))
            if load_valid
            else p.normal_load
        )
        if not (math.isfinite(normal_load) and normal_load > 0.0):
            normal_load, load_valid = p.normal_load, False
        if torque_valid:
            torque = float(s.torque_calibration.to_value(packet.torque_raw))
            mu = friction_from_shaft_torque(
                p, estimators["tire_slow"].acceleration, torque, normal_load
            )
            source = FrictionSource.MEASURED if load_valid else FrictionSource.ESTIMATED
        else:
            mu = friction_from_roller(
                p, roller_speed, estimators["roller_slow"].acceleration, normal_load
            )
            source = FrictionSource.ESTIMATED

        self.supervisor.check_measurements(current, tire_speed, roller_speed)
        step = self._base_step + counter_delta(packet.sample, self._base_sample)
        if self._fresh_pending:  # the first step published after a reconnect
            self._fresh_from_step = step
            self._fresh_pending = False
        sample = PlantSample(
            step=step,
            time=self._base_time + (step - self._base_step) * self.period,
            sample=packet.sample,
            tire_speed=tire_speed,
            roller_speed=roller_speed,
            current=current,
            applied_voltage=float(packet.applied_voltage),
            status=self.last_status,
            emergency_stop_latched=self.supervisor.emergency_stop_latched,
            over_current_tripped=self.supervisor.over_current_tripped
            or bool(packet.faults & Fault.OVER_CURRENT),
            over_speed_tripped=self.supervisor.over_speed_tripped,
            counters=dataclasses.replace(self.supervisor.counters),
            friction_coefficient=mu,
            friction_source=source,
            normal_load=normal_load,
            device_faults=packet.faults,
            speed_estimate_reinitialising=settling,
            sample_rate_implausible=self._rate_monitor.implausible,
        )
        self.last_step = step
        self._pending_step = step
        self.counters.samples_published += 1
        if self.awaiting_first_command:
            self._last_published = sample
            self._first_sample_time = now
        return sample

    def _first_sample_unanswered(self, now: float) -> bool:
        return (
            self.host_paced
            and self.awaiting_first_command
            and self._last_published is not None
            and self._last_published.sample == self._last_sample
            and now - self._first_sample_time >= FIRST_SAMPLE_REPUBLISH_INTERVAL
        )

    def _apply_rebase(self, rebase: _Rebase, packet: StatePacket, counts: tuple[int, int]) -> None:
        """The reset (or autostart) takes effect at this sample: it maps to the requested step."""
        self._rebase = None
        self._base_sample = rebase.from_sample
        self._base_step = rebase.step
        self._base_time = rebase.time
        self._fresh_from_step = rebase.step
        self._fresh_pending = False
        self._pending_step = None
        self._last_answered_step = None
        self.last_step = None
        if rebase.warm_speeds is not None:
            # The device jumped to the requested speeds (SET_STATE): start the filters there.
            for name, raw, speed in (
                ("tire", counts[0], rebase.warm_speeds[0]),
                ("roller", counts[1], rebase.warm_speeds[1]),
                ("tire_slow", counts[0], rebase.warm_speeds[0]),
                ("roller_slow", counts[1], rebase.warm_speeds[1]),
            ):
                self._estimators[name].reset(raw, speed)
            self._warmup_remaining = 0

    def _resume(self, packet: StatePacket, now: float) -> None:
        """First sample after a reconnect during a run.

        Same device boot: its sample counter kept counting, the step mapping
        holds.  After a reboot the counter restarted: the steps go on from
        the wall-clock length of the gap.  Either way only commands answering
        steps published from now on count (0 V until commanded afresh).
        """
        self._resume_pending = False
        if self._last_sample is None and self.last_step is not None:  # rebooted
            gap = max(1, round((now - self._last_sample_wall) / self.period))
            self._base_time += (self.last_step + gap - self._base_step) * self.period
            self._base_step = self.last_step + gap
            self._base_sample = packet.sample
        self._fresh_pending = True
        self._fresh_from_step = 2**63  # nothing counts until the next published step sets it
        self._pending_step = None

    # -- commands ------------------------------------------------------------------
    def _sample_of(self, step: int) -> int:
        return (self._base_sample + (step - self._base_step)) % UINT32_MODULUS

    def _send_decision(self, step: int, status: SafetyStatus) -> None:
        self._command_seq = (self._command_seq + 1) % UINT32_MODULUS
        packet = CommandPacket(
            self._command_seq,
            self._sample_of(step),
            int(CommandMode.VOLTAGE),
            status.applied_voltage,
        )
        self.last_status = status
        self._last_sent_voltage = status.applied_voltage
        try:
            self._send_packet(packet)
        except LinkError:
            self.counters.send_failures += 1

    def on_command(self, step: int, voltage: float, now: float | None = None) -> bool:
        """A ``MotorCommand``: forwarded through the safety rules (True) or ignored and counted."""
        now = self.clock() if now is None else now
        with self.lock:
            c = self.counters
            if not (self.connected and self.running) or self.last_step is None:
                c.ignored_commands += 1
                return False
            if step < self._fresh_from_step or (
                self._last_answered_step is not None and step <= self._last_answered_step
            ):
                c.stale_commands += 1
                return False
            if step > self.last_step:
                c.unexpected_commands += 1
                return False
            if step < self.last_step:
                c.late_commands += 1
            self.supervisor.receive_command(voltage, now)
            self._last_answered_step = step
            self.awaiting_first_command = False
            if self._pending_step is not None and step >= self._pending_step:
                self._pending_step = None
            self._send_decision(step, self.supervisor.decide(now))
            c.commands_forwarded += 1
            return True

    def poll(self, now: float | None = None, sample_arrived: bool = False) -> None:
        """Timeouts and changed decisions: answer with 0 V when no command is fresh (module
        docstring)."""
        now = self.clock() if now is None else now
        with self.lock:
            if not (self.connected and self.running) or self.last_step is None:
                return
            status = self.supervisor.decide(now)
            if status.command_timeout:
                if self.awaiting_first_command and self.host_paced:
                    # Like the plant in lockstep: the first command is awaited without timeout.
                    return
                if self._pending_step is not None and (self.host_paced or sample_arrived):
                    self.supervisor.count_timeout()
                    step, self._pending_step = self._pending_step, None
                    self._send_decision(step, status)
            elif status.applied_voltage != self._last_sent_voltage:
                self._send_decision(self.last_step, status)

    def stop_motor(self) -> None:
        """Command 0 V now (the driver is exiting): answers the latest sample, bypassing nothing."""
        with self.lock:
            if not self.connected:
                return
            self.supervisor.forget_command()
            step = self.last_step if self.last_step is not None else self._base_step
            self._send_decision(step, self.supervisor.decide(self.clock()))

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
            if not self.connected or self.info is None:
                return False, "reset refused: the device is not connected"
            if self._reset_operation is not None:
                return False, "reset refused: another reset is in progress"
            settable = bool(self.info.capabilities & Capability.SET_STATE)
            if not settable:
                measured = self.latest_speeds
                off = max(abs(measured[0] - tire_speed), abs(measured[1] - roller_speed))
                if off > self.settings.reset_speed_tolerance:
                    return False, (
                        "reset refused: this device cannot be set to a state (no SET_STATE) and "
                        "the bench "
                        f"runs at omega1 = {measured[0]:.3f}, omega2 = {measured[1]:.3f} rad/s, "
                        "not the "
                        f"requested {tire_speed:.3f}, {roller_speed:.3f} rad/s (tolerance "
                        f"{self.settings.reset_speed_tolerance} rad/s): bring the bench there first"
                    )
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
        self.supervisor.reset()
        self._rebase = _Rebase(ack.sample, operation.step, operation.time, operation.warm_speeds)
        self._rate_monitor.restart()
        self._settling_remaining = 0
        self.running = True
        self.awaiting_first_command = self.host_paced
        self._last_published = None
        self.last_status = SafetyStatus(
            emergency_stop_latched=self.supervisor.emergency_stop_latched
        )
        self._last_sent_voltage = None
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
