"""The bench's serial protocol: framing, checksum, versioned packet layouts.

docs/hardware_protocol.md is the specification; this module is its one
implementation on the host side and in the device simulator.

Frame on the wire (both directions)::

    COBS( version:u8 | type:u8 | body | crc16:u16le ) | 0x00

- COBS (consistent-overhead byte stuffing, the ``cobs`` package) removes
  every 0x00 from the frame, so 0x00 delimits frames and a receiver
  resynchronises at the next delimiter after any damage.
- CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0;
  check value 0x29B1 for b"123456789"; the ``crcmod`` package) over version,
  type and body, little-endian.  Its Hamming distance is 4 for frames this
  short: every error of 1–3 bits is detected; a random frame passes with
  probability 2⁻¹⁶ before the version, type and exact-length checks.
- ``version`` is :data:`PROTOCOL_VERSION`; a frame of another version is
  rejected (its layouts are not these).
- Each (version, type) has one fixed body length: a frame of another length
  is rejected, so a truncated frame can never be read as a shorter packet.

All fields are little-endian.  Device→host types are 0x01–0x7F, host→device
types 0x80–0xFF; a decoder accepts only the direction it listens to.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import struct
from dataclasses import dataclass, field
from typing import ClassVar

import crcmod.predefined
from cobs import cobs

from tirebench_model.counters import UINT32_MODULUS, counter_delta, sequence_is_newer

__all__ = [
    "UINT32_MODULUS",
    "counter_delta",
    "sequence_is_newer",
]  # re-exported: the wire's counters

#: Version byte of every frame; bumped when any layout changes.
PROTOCOL_VERSION = 1
FRAME_DELIMITER = b"\x00"
#: Largest decoded frame (version + type + body + CRC) in bytes.
MAX_FRAME_SIZE = 64
#: Largest COBS-encoded frame without its delimiter.
MAX_ENCODED_FRAME_SIZE = cobs.max_encoded_length(MAX_FRAME_SIZE)
HEADER = struct.Struct("<BB")
CRC = struct.Struct("<H")

crc16 = crcmod.predefined.mkPredefinedCrcFun("crc-ccitt-false")


class PacketType(enum.IntEnum):
    # device -> host
    STATE = 0x01
    INFO = 0x02
    FAULT = 0x03
    ACK = 0x04
    HEARTBEAT_REPLY = 0x05
    # host -> device
    COMMAND = 0x81
    HELLO = 0x82
    HEARTBEAT = 0x83
    CONFIGURE = 0x84
    CLEAR_FAULTS = 0x85
    SET_STATE = 0x86


class Direction(enum.Enum):
    DEVICE_TO_HOST = "device_to_host"
    HOST_TO_DEVICE = "host_to_device"


def direction_of(packet_type: int) -> Direction:
    return Direction.HOST_TO_DEVICE if packet_type & 0x80 else Direction.DEVICE_TO_HOST


class Capability(enum.IntFlag):
    """INFO.capabilities: what the device has and does."""

    LOAD_CELL = 0x0001  # normal-load readings in STATE are valid
    TORQUE_SENSOR = 0x0002  # shaft-torque readings in STATE are valid
    SET_STATE = 0x0004  # accepts SET_STATE (simulators only)
    HOST_PACED = 0x0008  # a simulator that waits for the answer to each sample
    DUTY_COMMANDS = 0x0010  # accepts COMMAND mode DUTY


class Status(enum.IntFlag):
    """STATE.status: the device's operating state for this sample."""

    MOTOR_ENABLED = 0x0001  # the last period applied a host command (not a stop)
    LOAD_VALID = 0x0002
    TORQUE_VALID = 0x0004
    STREAMING = 0x0008
    HOLDING = 0x0010  # host-paced simulator frozen after SET_STATE until commanded


class Fault(enum.IntFlag):
    """STATE.faults / FAULT.faults: latched faults; each stops the motor until cleared."""

    WATCHDOG = 0x0001  # no valid COMMAND within the watchdog timeout
    OVER_CURRENT = 0x0002  # hardware current comparator
    UNDER_VOLTAGE = 0x0004  # motor supply below its minimum
    ENCODER = 0x0008  # encoder signal error (illegal quadrature transition)
    COMMAND_INVALID = 0x0010  # a COMMAND value was not finite or had an unknown mode
    OVER_TEMPERATURE = 0x0020


#: Faults that stop the motor (all of them) and the one a reconnect clears.
STOPPING_FAULTS = (
    Fault.WATCHDOG
    | Fault.OVER_CURRENT
    | Fault.UNDER_VOLTAGE
    | Fault.ENCODER
    | Fault.COMMAND_INVALID
    | Fault.OVER_TEMPERATURE
)


class CommandMode(enum.IntEnum):
    VOLTAGE = 0  # value in volts
    DUTY = 1  # value in [-1, 1] of the supply voltage


class AckResult(enum.IntEnum):
    OK = 0
    UNSUPPORTED = 1
    INVALID_ARGUMENT = 2
    BUSY = 3


class ConfigureFlags(enum.IntFlag):
    STREAMING = 0x01


class SetStateFlags(enum.IntFlag):
    FRICTION_AT_STEADY_STATE = 0x01


class RejectReason(enum.StrEnum):
    """Why a received frame was not accepted (one counter each)."""

    COBS = "cobs"  # not valid COBS
    TOO_SHORT = "too_short"  # shorter than header + CRC
    OVERSIZE = "oversize"  # longer than MAX_ENCODED_FRAME_SIZE without a delimiter
    CRC = "crc"  # checksum mismatch
    VERSION = "version"  # another protocol version
    UNKNOWN_TYPE = "unknown_type"  # a type this version does not define
    WRONG_DIRECTION = "wrong_direction"  # a type the other end sends
    LENGTH = "length"  # body length differs from the type's layout


class FrameError(ValueError):
    """A received frame is rejected; ``reason`` says which check failed."""

    def __init__(self, reason: RejectReason, detail: str) -> None:
        super().__init__(f"{reason.value}: {detail}")
        self.reason = reason
        self.detail = detail


# ---------------------------------------------------------------------------
# packets


#: Each packet class's field names, in order (looked up per packet sent).
_FIELD_NAMES: dict[type, tuple[str, ...]] = {}


def _field_names(cls: type) -> tuple[str, ...]:
    names = _FIELD_NAMES.get(cls)
    if names is None:
        names = _FIELD_NAMES[cls] = tuple(f.name for f in dataclasses.fields(cls))
    return names


@dataclass(frozen=True)
class Packet:
    """Base of every packet: ``TYPE`` and the struct ``LAYOUT`` of its fields, in order."""

    TYPE: ClassVar[PacketType]
    LAYOUT: ClassVar[struct.Struct]

    def body(self) -> bytes:
        values = tuple(getattr(self, name) for name in _field_names(type(self)))
        try:
            return self.LAYOUT.pack(*values)
        except (struct.error, OverflowError) as error:
            raise ValueError(
                f"{type(self).__name__} {values} does not fit layout "
                f"{self.LAYOUT.format!r}: {error}"
            ) from error

    @classmethod
    def from_body(cls, body: bytes) -> Packet:
        if len(body) != cls.LAYOUT.size:
            raise FrameError(
                RejectReason.LENGTH,
                f"{cls.TYPE.name} body is {len(body)} bytes, "
                f"layout v{PROTOCOL_VERSION} has {cls.LAYOUT.size}",
            )
        return cls(*cls.LAYOUT.unpack(body))


@dataclass(frozen=True)
class StatePacket(Packet):
    """Device→host, once per control period: the sample k and what was applied before it.

    Attributes:
        sample: k, +1 per control period (mod 2³²).
        device_time_us: device clock at the sample [µs] (mod 2³²).
        tire_count, roller_count: quadrature encoder counts (mod 2³²).
        current_raw: current-sensor ADC code (unsigned).
        normal_load_raw, torque_raw: load-cell and torque-sensor ADC codes
            (signed; valid only with Status.LOAD_VALID / TORQUE_VALID).
        applied_voltage: armature voltage applied over the period that ended
            at this sample [V] (after the device's clip, 0 in a stop).
        command_seq: sequence number of the last accepted COMMAND.
        status: :class:`Status` bits.
        faults: latched :class:`Fault` bits.
        rx_errors: frames the device rejected since power-up (mod 2¹⁶).
    """

    TYPE: ClassVar[PacketType] = PacketType.STATE
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<IIIIHiifIHHH")

    sample: int
    device_time_us: int
    tire_count: int
    roller_count: int
    current_raw: int
    normal_load_raw: int
    torque_raw: int
    applied_voltage: float
    command_seq: int
    status: int
    faults: int
    rx_errors: int


@dataclass(frozen=True)
class InfoPacket(Packet):
    """Device→host, the answer to HELLO: what the device is and how it samples.

    Attributes:
        firmware_version: major·256 + minor.
        capabilities: :class:`Capability` bits.
        control_period_us: the sampling/command period [µs].
        tire_counts_per_revolution, roller_counts_per_revolution: encoder
            counts per revolution after quadrature decoding.
        supply_voltage: motor supply V_s [V] (what ±1 duty means).
        watchdog_timeout_ms: current watchdog timeout [ms].
        boot_id: random per power-up (tells a reboot from a reconnect).
        current_adc_bits: resolution of the current-sensor ADC.
        sample: the sample counter now.
    """

    TYPE: ClassVar[PacketType] = PacketType.INFO
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<HHIIIfHIBI")

    firmware_version: int
    capabilities: int
    control_period_us: int
    tire_counts_per_revolution: int
    roller_counts_per_revolution: int
    supply_voltage: float
    watchdog_timeout_ms: int
    boot_id: int
    current_adc_bits: int
    sample: int


@dataclass(frozen=True)
class FaultPacket(Packet):
    """Device→host, sent when a fault is raised: all latched faults and the new ones."""

    TYPE: ClassVar[PacketType] = PacketType.FAULT
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<IHH")

    sample: int
    faults: int
    raised: int


@dataclass(frozen=True)
class AckPacket(Packet):
    """Device→host answer to CONFIGURE, CLEAR_FAULTS and SET_STATE.

    Attributes:
        request_type: the request's :class:`PacketType`.
        seq: the request's sequence number.
        result: :class:`AckResult`.
        sample: the first sample whose STATE reflects the request.
    """

    TYPE: ClassVar[PacketType] = PacketType.ACK
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<BIBI")

    request_type: int
    seq: int
    result: int
    sample: int


@dataclass(frozen=True)
class HeartbeatReplyPacket(Packet):
    TYPE: ClassVar[PacketType] = PacketType.HEARTBEAT_REPLY
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<II")

    seq: int
    device_time_us: int


@dataclass(frozen=True)
class CommandPacket(Packet):
    """Host→device motor command; the only packet that feeds the watchdog.

    Attributes:
        seq: strictly increasing per host session (serial-number arithmetic
            mod 2³²); a COMMAND not newer than the last accepted is ignored.
        answered_sample: the sample k this command answers.
        mode: :class:`CommandMode`.
        value: volts (VOLTAGE) or duty in [−1, 1] (DUTY).
    """

    TYPE: ClassVar[PacketType] = PacketType.COMMAND
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<IIBf")

    seq: int
    answered_sample: int
    mode: int
    value: float


@dataclass(frozen=True)
class HelloPacket(Packet):
    """Host→device: start a session (resets the command sequence); answered by INFO."""

    TYPE: ClassVar[PacketType] = PacketType.HELLO
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<BI")

    host_protocol_version: int
    nonce: int


@dataclass(frozen=True)
class HeartbeatPacket(Packet):
    """Host→device link check; answered by HEARTBEAT_REPLY.  Does not feed the watchdog."""

    TYPE: ClassVar[PacketType] = PacketType.HEARTBEAT
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<I")

    seq: int


@dataclass(frozen=True)
class ConfigurePacket(Packet):
    """Host→device: watchdog timeout [ms] (5–10000) and :class:`ConfigureFlags`."""

    TYPE: ClassVar[PacketType] = PacketType.CONFIGURE
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<IHB")

    seq: int
    watchdog_timeout_ms: int
    flags: int


@dataclass(frozen=True)
class ClearFaultsPacket(Packet):
    """Host→device: clear the latched faults in ``mask`` (the motor stays at 0 V until
    commanded)."""

    TYPE: ClassVar[PacketType] = PacketType.CLEAR_FAULTS
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<IH")

    seq: int
    mask: int


@dataclass(frozen=True)
class SetStatePacket(Packet):
    """Host→device, simulators only (Capability.SET_STATE): set the simulated bench state.

    Real firmware answers ACK UNSUPPORTED.
    """

    TYPE: ClassVar[PacketType] = PacketType.SET_STATE
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<IdddB")

    seq: int
    tire_speed: float
    roller_speed: float
    current: float
    flags: int


PACKET_CLASSES: dict[int, type[Packet]] = {
    cls.TYPE: cls
    for cls in (
        StatePacket,
        InfoPacket,
        FaultPacket,
        AckPacket,
        HeartbeatReplyPacket,
        CommandPacket,
        HelloPacket,
        HeartbeatPacket,
        ConfigurePacket,
        ClearFaultsPacket,
        SetStatePacket,
    )
}


# ---------------------------------------------------------------------------
# frames


def frame_payload(packet: Packet, version: int = PROTOCOL_VERSION) -> bytes:
    """version | type | body | crc16 — the bytes COBS encodes."""
    content = HEADER.pack(version, int(packet.TYPE)) + packet.body()
    return content + CRC.pack(crc16(content))


def encode_frame(packet: Packet, version: int = PROTOCOL_VERSION) -> bytes:
    """One frame ready for the wire: COBS-encoded payload and the 0x00 delimiter.

    ``version`` other than :data:`PROTOCOL_VERSION` exists for tests of the
    receiver's version check.
    """
    encoded: bytes = cobs.encode(frame_payload(packet, version))  # cobs has no types
    return encoded + FRAME_DELIMITER


def decode_payload(payload: bytes, accept: Direction | None = None) -> Packet:
    """The packet in a COBS-decoded frame; :class:`FrameError` names the failed check."""
    if len(payload) < HEADER.size + CRC.size:
        raise FrameError(RejectReason.TOO_SHORT, f"{len(payload)} bytes")
    content, (received_crc,) = payload[: -CRC.size], CRC.unpack(payload[-CRC.size :])
    computed = crc16(content)
    if computed != received_crc:
        raise FrameError(
            RejectReason.CRC, f"received 0x{received_crc:04x}, computed 0x{computed:04x}"
        )
    version, packet_type = HEADER.unpack(content[: HEADER.size])
    if version != PROTOCOL_VERSION:
        raise FrameError(
            RejectReason.VERSION, f"frame version {version}, this host speaks {PROTOCOL_VERSION}"
        )
    cls = PACKET_CLASSES.get(packet_type)
    if cls is None:
        raise FrameError(RejectReason.UNKNOWN_TYPE, f"type 0x{packet_type:02x}")
    if accept is not None and direction_of(packet_type) is not accept:
        raise FrameError(
            RejectReason.WRONG_DIRECTION,
            f"{cls.TYPE.name} travels {direction_of(packet_type).value}",
        )
    return cls.from_body(content[HEADER.size :])


def decode_frame(frame: bytes, accept: Direction | None = None) -> Packet:
    """The packet in one COBS-encoded frame (without its delimiter)."""
    if len(frame) > MAX_ENCODED_FRAME_SIZE:
        raise FrameError(RejectReason.OVERSIZE, f"{len(frame)} bytes > {MAX_ENCODED_FRAME_SIZE}")
    try:
        payload = cobs.decode(frame)
    except cobs.DecodeError as error:
        raise FrameError(RejectReason.COBS, str(error)) from None
    return decode_payload(payload, accept)


@dataclass
class DecoderCounters:
    """What a :class:`FrameDecoder` has seen."""

    frames_accepted: int = 0
    rejected: dict[str, int] = field(default_factory=lambda: {r.value: 0 for r in RejectReason})
    bytes_received: int = 0
    empty_frames: int = 0  # back-to-back delimiters (harmless: a sender's resync)

    @property
    def frames_rejected(self) -> int:
        return sum(self.rejected.values())


class FrameDecoder:
    """Splits a byte stream at 0x00 delimiters and decodes each frame.

    Damaged frames are counted by :class:`RejectReason` and dropped; the
    decoder resynchronises at the next delimiter.  A run of bytes longer than
    any frame without a delimiter is dropped as it arrives (``oversize``,
    counted once per run), so garbage cannot grow the buffer.

    Args:
        accept: the direction this end receives; packets of the other
            direction are rejected (``wrong_direction``).
    """

    def __init__(self, accept: Direction | None = None) -> None:
        self.accept = accept
        self.counters = DecoderCounters()
        self.last_error: FrameError | None = None
        self._buffer = bytearray()
        self._discarding = False

    def reset(self) -> None:
        """Forget a partial frame (e.g. after a reconnect)."""
        self._buffer.clear()
        self._discarding = False

    def _reject(self, error: FrameError) -> None:
        self.counters.rejected[error.reason.value] += 1
        self.last_error = error

    def feed(self, data: bytes) -> list[Packet]:
        """Packets completed by ``data``, in order."""
        self.counters.bytes_received += len(data)
        packets: list[Packet] = []
        start = 0
        while start < len(data):
            end = data.find(FRAME_DELIMITER, start)
            chunk = data[start:] if end < 0 else data[start:end]
            if not self._discarding:
                self._buffer += chunk
                if len(self._buffer) > MAX_ENCODED_FRAME_SIZE:
                    self._reject(
                        FrameError(
                            RejectReason.OVERSIZE,
                            f"more than {MAX_ENCODED_FRAME_SIZE} bytes without a delimiter",
                        )
                    )
                    self._buffer.clear()
                    self._discarding = True
            if end < 0:
                break
            if self._discarding:
                self._discarding = False
            elif not self._buffer:
                self.counters.empty_frames += 1
            else:
                frame = bytes(self._buffer)
                self._buffer.clear()
                try:
                    packet = decode_frame(frame, self.accept)
                except FrameError as error:
                    self._reject(error)
                else:
                    self.counters.frames_accepted += 1
                    packets.append(packet)
            start = end + 1
        return packets


def is_finite_float32(value: float) -> bool:
    """``value`` survives packing to float32 as a finite number."""
    if not math.isfinite(value):
        return False
    try:
        (packed,) = struct.unpack("<f", struct.pack("<f", value))
    except (OverflowError, struct.error):
        return False
    return math.isfinite(packed)
