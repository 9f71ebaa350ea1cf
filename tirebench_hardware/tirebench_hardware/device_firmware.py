"""The bench's microcontroller as a model: protocol, watchdog, sensors, the bench physics.

:class:`DeviceFirmware` does what docs/hardware_protocol.md requires of the
firmware, one control period at a time, with the bench model
(:class:`~tirebench_model.simulator.BenchSimulator`) as the hardware behind
it.  It has no I/O and no clock of its own: the caller feeds received bytes,
asks for the next sample's STATE frame, and advances one period, passing the
wall-clock time ``now`` the watchdog is measured in.
:mod:`~tirebench_plant.device_simulator` puts it behind a
pseudo-terminal with real-time or host-paced timing.

One period k → k+1 (:meth:`DeviceFirmware.advance`):

1. Watchdog: if a command was accepted since the last session start or
   fault clear ("armed") and none has arrived for ``watchdog_timeout``,
   latch Fault.WATCHDOG and send a FAULT packet.
2. The voltage of the period: 0 V (the stop mode: armature terminals
   shorted through the bridge's low side, a dynamic brake —
   :mod:`tirebench_model.safety`) while any fault is latched or no command
   is held; else the held command (volts, or duty × V_s), clipped to ±V_s.
3. A pending SET_STATE replaces the period's integration (simulators only).
4. Integrate the bench over one period with that voltage; advance the
   shaft angles (trapezoid rule on ω), the sample counter and the clock.
5. Hardware over-current comparator: |i| > its trip level latches
   Fault.OVER_CURRENT.

The STATE of sample k (:meth:`DeviceFirmware.state_packet`) carries the
sensor readings at t_k and the voltage applied over period k−1.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from tirebench_model.dynamics import BenchState
from tirebench_model.parameters import BenchParameters
from tirebench_model.sensor_models import (
    AnalogSensorModel,
    EncoderModel,
    default_current_sensor,
    default_load_cell,
    default_torque_sensor,
)
from tirebench_model.simulator import BenchSimulator

from .protocol import (
    STOPPING_FAULTS,
    UINT32_MODULUS,
    AckPacket,
    AckResult,
    Capability,
    ClearFaultsPacket,
    CommandMode,
    CommandPacket,
    ConfigureFlags,
    ConfigurePacket,
    Direction,
    Fault,
    FaultPacket,
    FrameDecoder,
    HeartbeatPacket,
    HeartbeatReplyPacket,
    HelloPacket,
    InfoPacket,
    Packet,
    SetStateFlags,
    SetStatePacket,
    StatePacket,
    Status,
    encode_frame,
    sequence_is_newer,
)

PACINGS = ("realtime", "host")
FIRMWARE_VERSION = 0x0100  # 1.0
#: Watchdog timeouts the firmware accepts from CONFIGURE [ms].
WATCHDOG_RANGE_MS = (5, 10_000)


@dataclass(frozen=True)
class DeviceConfig:
    """The simulated device: sampling, sensors, watchdog, pacing.

    Attributes:
        control_period: T [s], sampling and command period.
        tire_encoder, roller_encoder: encoder models.
        current_sensor: current sensor and its ADC.
        load_cell, torque_sensor: optional sensors (None: not fitted).
        watchdog_timeout: initial watchdog timeout [s] (the host may CONFIGURE it).
        pacing: ``realtime`` (a tick every T of wall time, like firmware) or
            ``host`` (each tick waits for the host's answer to the last
            sample, up to the watchdog: hardware-in-the-loop on simulated time).
        over_current_trip: hardware comparator level [A]; None: 2 × the set's current_limit.
        supports_set_state: accept SET_STATE (False: behave like real firmware).
        seed: seed of the sensor noise and the initial shaft angles.
    """

    control_period: float = 1e-3
    tire_encoder: EncoderModel = field(default_factory=EncoderModel)
    roller_encoder: EncoderModel = field(default_factory=EncoderModel)
    current_sensor: AnalogSensorModel = field(default_factory=default_current_sensor)
    load_cell: AnalogSensorModel | None = None
    torque_sensor: AnalogSensorModel | None = None
    watchdog_timeout: float = 0.05
    pacing: str = "realtime"
    over_current_trip: float | None = None
    supports_set_state: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.control_period) and 1e-4 <= self.control_period <= 0.1):
            raise ValueError(
                f"device control_period must be in [1e-4, 0.1] s, got {self.control_period!r}"
            )
        low, high = WATCHDOG_RANGE_MS
        if not (
            math.isfinite(self.watchdog_timeout) and low <= self.watchdog_timeout * 1e3 <= high
        ):
            raise ValueError(
                f"device watchdog_timeout must be in [{low / 1e3}, {high / 1e3}] s, "
                f"got {self.watchdog_timeout!r}"
            )
        if self.pacing not in PACINGS:
            raise ValueError(f"device pacing {self.pacing!r} is not one of {PACINGS}")
        if self.over_current_trip is not None and not (
            math.isfinite(self.over_current_trip) and self.over_current_trip > 0
        ):
            raise ValueError(
                f"over_current_trip must be a positive number of amperes, got "
                f"{self.over_current_trip!r}"
            )

    @classmethod
    def with_sensors(
        cls, load_cell: bool = False, torque_sensor: bool = False, **values: object
    ) -> DeviceConfig:
        """A config with the default load cell and/or torque sensor fitted."""
        return cls(
            load_cell=default_load_cell() if load_cell else None,
            torque_sensor=default_torque_sensor() if torque_sensor else None,
            **values,  # type: ignore[arg-type]  # DeviceConfig's own fields: it checks the names
        )


@dataclass(frozen=True)
class SampleRecord:
    """The truth behind one STATE (recorded when ``record=True``).

    Attributes:
        sample: k.
        time: device time t_k [s].
        tire_speed, roller_speed [rad/s], current [A]: the true state at t_k.
        slip_velocity [m/s], friction_coefficient [-]: true contact values at t_k.
        applied_voltage: voltage applied over period k−1 [V].
        command_seq: seq of the command that set it (None: a stop).
        faults: latched faults at t_k.
    """

    sample: int
    time: float
    tire_speed: float
    roller_speed: float
    current: float
    slip_velocity: float
    friction_coefficient: float
    applied_voltage: float
    command_seq: int | None
    faults: int


@dataclass
class FirmwareCounters:
    commands_accepted: int = 0
    commands_duplicate: int = 0  # seq not newer than the last accepted
    commands_invalid: int = 0  # non-finite value or unknown mode (latches COMMAND_INVALID)
    watchdog_trips: int = 0
    over_current_trips: int = 0
    set_states: int = 0
    unsupported_requests: int = 0


class DeviceFirmware:
    """See the module docstring.

    Args:
        params: the bench being simulated.
        config: the device.
        record: keep a :class:`SampleRecord` per sample (tests, analysis).
        record_limit: most records kept (oldest dropped).
    """

    def __init__(
        self,
        params: BenchParameters,
        config: DeviceConfig | None = None,
        *,
        record: bool = False,
        record_limit: int = 1_000_000,
    ) -> None:
        self.params = params
        self.config = config if config is not None else DeviceConfig()
        self.rng = np.random.default_rng(self.config.seed)
        self.simulator = BenchSimulator(params)
        self.decoder = FrameDecoder(accept=Direction.HOST_TO_DEVICE)
        self.counters = FirmwareCounters()
        self.boot_id = random.Random(self.config.seed).getrandbits(32)
        self.period = self.config.control_period
        self.over_current_trip = (
            self.config.over_current_trip
            if self.config.over_current_trip is not None
            else 2.0 * params.current_limit
        )
        self.watchdog_timeout = self.config.watchdog_timeout
        self.sample = 0
        self.time = 0.0
        self.tire_angle = float(self.rng.uniform(0.0, 2.0 * math.pi))
        self.roller_angle = float(self.rng.uniform(0.0, 2.0 * math.pi))
        self.faults = Fault(0)
        self.streaming = False
        self.applied_voltage = 0.0
        self.applied_seq: int | None = None
        self.records: deque[SampleRecord] | None = deque(maxlen=record_limit) if record else None
        self.accepted_commands: deque[CommandPacket] | None = (
            deque(maxlen=record_limit) if record else None
        )
        self._outbox: list[bytes] = []
        self._start_session()
        self._pending_state: SetStatePacket | None = None
        self.holding = False
        # Sensor faults a test injects (inject_encoder_offset, stall_reports).
        self.encoder_offsets = (0, 0)
        self._silent_until = -math.inf

    # -- session -----------------------------------------------------------------
    def _start_session(self) -> None:
        """A new host session (power-up, HELLO, reconnect): no command, watchdog disarmed."""
        self.last_seq: int | None = None
        self.held: CommandPacket | None = None
        self.last_command_time = -math.inf
        self.armed = False
        self.answered = False

    def disconnect(self) -> None:
        """The link went away (cable pulled): stop streaming; the physics goes on."""
        self.streaming = False
        self.holding = False
        self.decoder.reset()
        self._outbox.clear()

    @property
    def capabilities(self) -> Capability:
        caps = Capability.DUTY_COMMANDS
        if self.config.load_cell is not None:
            caps |= Capability.LOAD_CELL
        if self.config.torque_sensor is not None:
            caps |= Capability.TORQUE_SENSOR
        if self.config.supports_set_state:
            caps |= Capability.SET_STATE
        if self.config.pacing == "host":
            caps |= Capability.HOST_PACED
        return caps

    def info_packet(self) -> InfoPacket:
        return InfoPacket(
            firmware_version=FIRMWARE_VERSION,
            capabilities=int(self.capabilities),
            control_period_us=round(self.period * 1e6),
            tire_counts_per_revolution=self.config.tire_encoder.counts_per_revolution,
            roller_counts_per_revolution=self.config.roller_encoder.counts_per_revolution,
            supply_voltage=self.params.supply_voltage,
            watchdog_timeout_ms=round(self.watchdog_timeout * 1e3),
            boot_id=self.boot_id,
            current_adc_bits=int(
                math.log2(
                    self.config.current_sensor.raw_max - self.config.current_sensor.raw_min + 1
                )
            ),
            sample=self.sample % UINT32_MODULUS,
        )

    # -- receiving -----------------------------------------------------------------
    def receive(self, data: bytes, now: float) -> None:
        """Bytes from the host; answers go to the outbox (:meth:`take_output`)."""
        for packet in self.decoder.feed(data):
            self._handle(packet, now)

    def _send(self, packet: Packet) -> None:
        self._outbox.append(encode_frame(packet))

    def _ack(self, request: Packet, seq: int, result: AckResult) -> None:
        self._send(
            AckPacket(int(request.TYPE), seq, int(result), (self.sample + 1) % UINT32_MODULUS)
        )

    def _handle(self, packet: Packet, now: float) -> None:
        if isinstance(packet, CommandPacket):
            self._on_command(packet, now)
        elif isinstance(packet, HelloPacket):
            self._start_session()
            self._send(self.info_packet())
        elif isinstance(packet, HeartbeatPacket):
            self._send(HeartbeatReplyPacket(packet.seq, self._time_us()))
        elif isinstance(packet, ConfigurePacket):
            low, high = WATCHDOG_RANGE_MS
            if not low <= packet.watchdog_timeout_ms <= high:
                self._ack(packet, packet.seq, AckResult.INVALID_ARGUMENT)
                return
            self.watchdog_timeout = packet.watchdog_timeout_ms * 1e-3
            self.streaming = bool(packet.flags & ConfigureFlags.STREAMING)
            self._ack(packet, packet.seq, AckResult.OK)
        elif isinstance(packet, ClearFaultsPacket):
            self.faults &= ~Fault(packet.mask & int(STOPPING_FAULTS))
            # 0 V until commanded afresh, whatever was held before the fault.
            self.held = None
            self.armed = False
            self._ack(packet, packet.seq, AckResult.OK)
        elif isinstance(packet, SetStatePacket):
            values = (packet.tire_speed, packet.roller_speed, packet.current)
            if not self.config.supports_set_state:
                self.counters.unsupported_requests += 1
                self._ack(packet, packet.seq, AckResult.UNSUPPORTED)
            elif not all(math.isfinite(v) for v in values):
                self._ack(packet, packet.seq, AckResult.INVALID_ARGUMENT)
            else:
                self._pending_state = packet
                self._ack(packet, packet.seq, AckResult.OK)
        else:  # a device->host type cannot get here (the decoder rejects the direction)
            self.counters.unsupported_requests += 1

    def _on_command(self, command: CommandPacket, now: float) -> None:
        if self.last_seq is not None and not sequence_is_newer(command.seq, self.last_seq):
            self.counters.commands_duplicate += 1
            return
        self.last_seq = command.seq
        if command.mode not in (CommandMode.VOLTAGE, CommandMode.DUTY) or not math.isfinite(
            command.value
        ):
            # A host that sends this is broken: stop and latch.
            self.counters.commands_invalid += 1
            self._raise(Fault.COMMAND_INVALID)
            self.held = None
            return
        self.counters.commands_accepted += 1
        if self.accepted_commands is not None:
            self.accepted_commands.append(command)
        self.held = command
        self.last_command_time = now
        self.armed = True
        if command.answered_sample == self.sample % UINT32_MODULUS:
            self.answered = True
            self.holding = False

    def _raise(self, fault: Fault) -> None:
        raised = fault & ~self.faults
        self.faults |= fault
        if raised:
            self._send(FaultPacket(self.sample % UINT32_MODULUS, int(self.faults), int(raised)))

    # -- pacing ----------------------------------------------------------------
    def awaiting_host(self, now: float) -> bool:
        """Host pacing: the tick should wait for the host's answer to the current sample."""
        if self.config.pacing != "host" or not self.streaming:
            return False
        if self.holding:
            return True
        if self._pending_state is not None or self.faults:
            return False
        return (
            self.armed
            and not self.answered
            and now - self.last_command_time <= self.watchdog_timeout
        )

    @property
    def answer_ready(self) -> bool:
        """Host pacing: the current period can run now (its answer, or a SET_STATE, has arrived)."""
        return self.config.pacing == "host" and (self.answered or self._pending_state is not None)

    def watchdog_deadline(self) -> float:
        """Wall time at which the watchdog trips if no command comes (inf while disarmed)."""
        return self.last_command_time + self.watchdog_timeout if self.armed else math.inf

    # -- one period ----------------------------------------------------------------
    def _period_voltage(self) -> float:
        command = self.held
        if self.faults & STOPPING_FAULTS or command is None:
            self.applied_seq = None
            return 0.0
        supply = self.params.supply_voltage
        value = command.value * supply if command.mode == CommandMode.DUTY else command.value
        self.applied_seq = command.seq
        return min(max(value, -supply), supply)

    def advance(self, now: float) -> None:
        """Run period k (see module docstring) and move to sample k+1."""
        if (
            self.armed
            and not self.faults & Fault.WATCHDOG
            and now - self.last_command_time > self.watchdog_timeout
        ):
            self.counters.watchdog_trips += 1
            self.armed = False
            self._raise(Fault.WATCHDOG)
        voltage = self._period_voltage()
        sim = self.simulator
        w1, w2 = sim.tire_speed, sim.roller_speed
        pending = self._pending_state
        if pending is not None:
            self._pending_state = None
            steady = bool(pending.flags & SetStateFlags.FRICTION_AT_STEADY_STATE)
            sim.reset(
                tire_speed=pending.tire_speed,
                roller_speed=pending.roller_speed,
                current=pending.current,
                friction_state=None if steady else np.zeros(sim.dynamics.state_size),
                time=sim.time,
            )
            self.counters.set_states += 1
            voltage, self.applied_seq = 0.0, None
            self.holding = self.config.pacing == "host"
            self.armed = False  # no watchdog while frozen; re-armed by the next command
        else:
            sim.step(voltage, self.period)
            self.tire_angle += 0.5 * (w1 + sim.tire_speed) * self.period
            self.roller_angle += 0.5 * (w2 + sim.roller_speed) * self.period
        self.applied_voltage = voltage
        self.sample += 1
        self.time += self.period
        self.answered = False
        if abs(sim.current) > self.over_current_trip and not self.faults & Fault.OVER_CURRENT:
            self.counters.over_current_trips += 1
            self._raise(Fault.OVER_CURRENT)

    # -- reporting -----------------------------------------------------------------
    def _time_us(self) -> int:
        return round(self.time * 1e6) % UINT32_MODULUS

    def _shaft_torque(self, state: BenchState) -> float:
        """T_s between rotor and tire [N·m], read on the tire side of the sensor.

        The tire alone (I1, without the rotor's J_m) obeys I1·dω1/dt = T_s + μ·F_n·R1,
        and the whole axis (I1 + J_m)·dω1/dt = K_m·i − B·ω1 + μ·F_n·R1 (docs/model.md §2), so
        T_s = I1·dω1/dt − μ·F_n·R1 with dω1/dt from the axis equation.
        """
        p = self.params
        mu = state.friction_coefficient
        contact = mu * p.normal_load * p.tire_radius
        tire_acceleration = (
            p.tire_axis_torque_constant * state.current
            - p.tire_viscous_friction * state.tire_speed
            + contact
        ) / p.tire_axis_inertia
        return p.tire_inertia * tire_acceleration - contact

    def state_packet(self) -> StatePacket:
        """STATE of the current sample: the sensors now and the last period's voltage."""
        sim, config, rng = self.simulator, self.config, self.rng
        state = sim.state
        status = Status(0)
        if self.applied_seq is not None:
            status |= Status.MOTOR_ENABLED
        if self.streaming:
            status |= Status.STREAMING
        if self.holding:
            status |= Status.HOLDING
        load_raw = torque_raw = 0
        if config.load_cell is not None:
            load_raw = config.load_cell.raw(self.params.normal_load, rng)
            status |= Status.LOAD_VALID
        if config.torque_sensor is not None:
            torque_raw = config.torque_sensor.raw(self._shaft_torque(state), rng)
            status |= Status.TORQUE_VALID
        if self.records is not None and not (
            self.records and self.records[-1].sample == self.sample
        ):
            self.records.append(
                SampleRecord(
                    self.sample,
                    self.time,
                    state.tire_speed,
                    state.roller_speed,
                    state.current,
                    state.slip_velocity,
                    state.friction_coefficient,
                    self.applied_voltage,
                    self.applied_seq,
                    int(self.faults),
                )
            )
        return StatePacket(
            sample=self.sample % UINT32_MODULUS,
            device_time_us=self._time_us(),
            tire_count=(config.tire_encoder.count(self.tire_angle, rng) + self.encoder_offsets[0])
            % UINT32_MODULUS,
            roller_count=(
                config.roller_encoder.count(self.roller_angle, rng) + self.encoder_offsets[1]
            )
            % UINT32_MODULUS,
            current_raw=config.current_sensor.raw(state.current, rng),
            normal_load_raw=load_raw,
            torque_raw=torque_raw,
            applied_voltage=self.applied_voltage,
            command_seq=(self.last_seq or 0) % UINT32_MODULUS,
            status=int(status),
            faults=int(self.faults),
            rx_errors=self.decoder.counters.frames_rejected % (1 << 16),
        )

    # -- fault injection (tests) -----------------------------------------------------
    def inject_encoder_offset(self, tire: int = 0, roller: int = 0) -> None:
        """From the next STATE on, the encoder counts are offset by these many counts for good
        (an encoder that lost its reference: an index reset, a burst of lost edges)."""
        self.encoder_offsets = (self.encoder_offsets[0] + tire, self.encoder_offsets[1] + roller)

    def stall_reports(self, duration: float) -> None:
        """Send no STATE for ``duration`` [s] of device time while the bench runs on: the host
        sees a gap in the sample counter, the counts after it consistent with the motion."""
        self._silent_until = self.time + duration

    def report_sample(self) -> None:
        """Queue the current sample's STATE (when the host has turned streaming on)."""
        if self.streaming and self.time >= self._silent_until:
            self._outbox.append(encode_frame(self.state_packet()))

    def take_output(self) -> bytes:
        """Frames queued for the host since the last call."""
        out = b"".join(self._outbox)
        self._outbox.clear()
        return out
