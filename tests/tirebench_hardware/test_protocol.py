"""The serial protocol: framing, checksum, layouts, and rejection of every kind of damage."""

from __future__ import annotations

import itertools
import re
import struct
from pathlib import Path

import numpy as np
import pytest
from cobs import cobs

from tirebench_hardware import protocol as P
from tirebench_hardware.fault_injection import FrameCorruption, StreamCorruptor

DOC = Path(__file__).resolve().parents[2] / "docs" / "hardware_protocol.md"

STATE = P.StatePacket(
    sample=123456,
    device_time_us=4_000_000_123,
    tire_count=2**32 - 5,
    roller_count=77,
    current_raw=2100,
    normal_load_raw=-42920,
    torque_raw=51234,
    applied_voltage=-3.5,
    command_seq=99,
    status=int(P.Status.MOTOR_ENABLED | P.Status.STREAMING),
    faults=0,
    rx_errors=3,
)

EXAMPLES: list[P.Packet] = [
    STATE,
    P.InfoPacket(0x0102, 0x001F, 1000, 4096, 16384, 24.0, 50, 0xDEADBEEF, 12, 7),
    P.FaultPacket(5, int(P.Fault.WATCHDOG | P.Fault.OVER_CURRENT), int(P.Fault.OVER_CURRENT)),
    P.AckPacket(int(P.PacketType.SET_STATE), 17, int(P.AckResult.OK), 2**32 - 1),
    P.HeartbeatReplyPacket(8, 1234),
    P.CommandPacket(2**32 - 1, 10, int(P.CommandMode.VOLTAGE), 12.25),
    P.HelloPacket(P.PROTOCOL_VERSION, 0xCAFEF00D),
    P.HeartbeatPacket(3),
    P.ConfigurePacket(4, 1000, int(P.ConfigureFlags.STREAMING)),
    P.ClearFaultsPacket(5, int(P.STOPPING_FAULTS)),
    P.SetStatePacket(6, 66.6666, 22.2222, 0.7512, int(P.SetStateFlags.FRICTION_AT_STEADY_STATE)),
]


def test_crc_is_ccitt_false_with_its_check_value() -> None:
    # The catalogue check value of CRC-16/CCITT-FALSE, and a bitwise reference implementation.
    assert P.crc16(b"123456789") == 0x29B1

    def reference(data: bytes) -> int:
        crc = 0xFFFF
        for byte in data:
            crc ^= byte << 8
            for _ in range(8):
                crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
                crc &= 0xFFFF
        return crc

    rng = np.random.default_rng(1)
    for length in (1, 7, 44, 64):
        data = rng.integers(0, 256, length, dtype=np.uint8).tobytes()
        assert P.crc16(data) == reference(data)


@pytest.mark.parametrize("packet", EXAMPLES, ids=lambda p: type(p).__name__)
def test_every_packet_round_trips_through_a_frame(packet: P.Packet) -> None:
    frame = P.encode_frame(packet)
    assert frame.endswith(P.FRAME_DELIMITER) and P.FRAME_DELIMITER not in frame[:-1]
    decoded = P.decode_frame(frame[:-1])
    # The examples' float32 values are exactly representable, so equality is exact.
    assert type(decoded) is type(packet) and decoded == packet
    payload = cobs.decode(frame[:-1])
    assert payload[0] == P.PROTOCOL_VERSION and payload[1] == packet.TYPE
    assert len(payload) == 2 + packet.LAYOUT.size + 2 <= P.MAX_FRAME_SIZE


def test_layout_sizes_match_the_document() -> None:
    text = DOC.read_text(encoding="utf-8")
    assert P.StatePacket.LAYOUT.size == int(
        re.search(r"STATE \| see below \((\d+) B\)", text).group(1)
    )
    assert P.InfoPacket.LAYOUT.size == int(
        re.search(r"INFO \| see below \((\d+) B\)", text).group(1)
    )
    assert len(P.encode_frame(STATE)) == int(re.search(r"sends (\d+) B per sample", text).group(1))
    command = P.encode_frame(P.CommandPacket(1, 1, 0, 1.0))
    assert len(command) == int(re.search(r"the host (\d+) B per\s+command", text).group(1))
    # The documented type codes are the implemented ones.
    for packet_type in P.PacketType:
        assert f"| 0x{packet_type.value:02X} | {packet_type.name} |" in text


def test_a_value_that_does_not_fit_its_field_is_refused_when_encoding() -> None:
    with pytest.raises(ValueError, match="CommandPacket"):
        P.encode_frame(P.CommandPacket(2**32, 0, 0, 1.0))
    with pytest.raises(ValueError, match="does not fit"):
        P.encode_frame(P.CommandPacket(1, 0, 0, 1e39))


def test_decoder_reassembles_frames_split_at_any_byte() -> None:
    stream = b"".join(P.encode_frame(p) for p in EXAMPLES)
    rng = np.random.default_rng(2)
    cuts = sorted(rng.choice(len(stream), size=30, replace=False))
    decoder = P.FrameDecoder()
    got: list[P.Packet] = []
    for start, end in itertools.pairwise([0, *cuts, len(stream)]):
        got += decoder.feed(stream[start:end])
    assert got == EXAMPLES
    assert (
        decoder.counters.frames_accepted == len(EXAMPLES) and decoder.counters.frames_rejected == 0
    )


def _reasons(decoder: P.FrameDecoder) -> dict[str, int]:
    return {reason: n for reason, n in decoder.counters.rejected.items() if n}


def test_every_one_and_two_bit_error_in_a_state_frame_is_rejected() -> None:
    # CRC-16/CCITT has Hamming distance 4 at this length: no 1- or 2-bit error may pass.
    frame = bytearray(P.encode_frame(STATE)[:-1])
    bits = len(frame) * 8
    for first in range(bits):
        for second in range(first, bits):
            damaged = bytearray(frame)
            damaged[first // 8] ^= 1 << (first % 8)
            if second != first:
                damaged[second // 8] ^= 1 << (second % 8)
            # A flip may create a 0x00 and split the frame: each part must be rejected.
            for part in bytes(damaged).split(P.FRAME_DELIMITER):
                if part:
                    with pytest.raises(P.FrameError):
                        P.decode_frame(part)


def test_wrong_version_is_rejected_as_such_even_with_a_valid_crc() -> None:
    decoder = P.FrameDecoder(accept=P.Direction.DEVICE_TO_HOST)
    for version in (0, 2, 255):
        assert decoder.feed(P.encode_frame(STATE, version=version)) == []
    assert _reasons(decoder) == {"version": 3}
    assert "this host speaks 1" in str(decoder.last_error)


def test_truncated_frames_are_rejected_and_do_not_damage_the_next_frame() -> None:
    frame = P.encode_frame(STATE)
    decoder = P.FrameDecoder(accept=P.Direction.DEVICE_TO_HOST)
    for keep in range(1, len(frame) - 1):
        # The cut frame still ends with a delimiter; the next, intact frame must decode.
        assert decoder.feed(frame[:keep] + P.FRAME_DELIMITER + frame) == [STATE]
    assert decoder.counters.frames_rejected == len(frame) - 2
    assert set(_reasons(decoder)) <= {"cobs", "too_short", "crc", "length"}


def test_a_valid_crc_over_the_wrong_length_is_a_length_error() -> None:
    content = P.HEADER.pack(P.PROTOCOL_VERSION, P.PacketType.STATE) + STATE.body()[:-2]
    frame = cobs.encode(content + P.CRC.pack(P.crc16(content)))
    with pytest.raises(P.FrameError) as error:
        P.decode_frame(frame)
    assert error.value.reason is P.RejectReason.LENGTH


def test_unknown_type_and_wrong_direction_are_rejected() -> None:
    content = P.HEADER.pack(P.PROTOCOL_VERSION, 0x7E) + b"\x01\x02"
    unknown = cobs.encode(content + P.CRC.pack(P.crc16(content))) + P.FRAME_DELIMITER
    host = P.FrameDecoder(accept=P.Direction.DEVICE_TO_HOST)
    device = P.FrameDecoder(accept=P.Direction.HOST_TO_DEVICE)
    assert host.feed(unknown + P.encode_frame(P.CommandPacket(1, 1, 0, 1.0))) == []
    assert _reasons(host) == {"unknown_type": 1, "wrong_direction": 1}
    assert device.feed(P.encode_frame(STATE)) == []
    assert _reasons(device) == {"wrong_direction": 1}


def test_garbage_without_delimiters_is_dropped_without_growing_the_buffer() -> None:
    rng = np.random.default_rng(3)
    garbage = bytes(b or 1 for b in rng.integers(0, 256, 10_000, dtype=np.uint8).tobytes())
    decoder = P.FrameDecoder(accept=P.Direction.DEVICE_TO_HOST)
    for start in range(0, len(garbage), 333):
        assert decoder.feed(garbage[start : start + 333]) == []
        assert len(decoder._buffer) <= P.MAX_ENCODED_FRAME_SIZE
    # One oversize run, counted once; the decoder resumes at the next delimiter.
    assert decoder.feed(P.FRAME_DELIMITER + P.encode_frame(STATE)) == [STATE]
    assert _reasons(decoder) == {"oversize": 1}


def test_random_damage_is_always_rejected_and_intact_frames_always_pass() -> None:
    # The fault injector's four kinds over 3000 frames: the receiver accepts exactly the intact
    # ones.
    corruption = FrameCorruption(flip=0.2, truncate=0.15, garbage=0.15, wrong_version=0.1, seed=4)
    corrupt = StreamCorruptor(corruption)
    decoder = P.FrameDecoder(accept=P.Direction.DEVICE_TO_HOST)
    sent_intact, received = [], []
    for k in range(3000):
        packet = P.StatePacket(k, k * 1000, 3 * k, 7 * k, 2048, 0, 0, 1.0, k, 0, 0, 0)
        received += decoder.feed(corrupt(P.encode_frame(packet)))
        if corruption.intact:
            sent_intact.append(packet)
    assert received == sent_intact
    assert decoder.counters.frames_accepted == len(sent_intact)
    # Every damaged frame was rejected (garbage bursts may count as several rejected frames).
    assert decoder.counters.frames_rejected >= corruption.damaged
    assert decoder.counters.rejected["version"] == corruption.counts["wrong_version"]
    assert all(
        corruption.counts[kind] > 100 for kind in ("flip", "truncate", "garbage", "wrong_version")
    )


def test_sequence_and_counter_arithmetic_wrap_at_two_to_the_32() -> None:
    assert P.sequence_is_newer(1, 0) and P.sequence_is_newer(0, 2**32 - 1)
    assert not P.sequence_is_newer(5, 5) and not P.sequence_is_newer(4, 5)
    assert not P.sequence_is_newer(2**31, 0)  # exactly half-way: ambiguous, not newer
    assert P.counter_delta(3, 2**32 - 2) == 5
    assert P.counter_delta(2**32 - 2, 3) == -5
    assert P.counter_delta(10, 10) == 0


def test_float32_check() -> None:
    assert P.is_finite_float32(24.0) and P.is_finite_float32(-3.4e38)
    assert not P.is_finite_float32(float("nan")) and not P.is_finite_float32(1e39)
    assert struct.unpack("<f", struct.pack("<f", 12.25))[0] == 12.25
