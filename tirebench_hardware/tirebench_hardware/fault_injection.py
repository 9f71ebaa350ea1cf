"""Damage to frames on the wire, for testing that receivers reject and count it.

:class:`FrameCorruption` corrupts whole frames (COBS-encoded bytes with
their 0x00 delimiter) with given probabilities, each frame at most one way:

``flip``           1–3 random bits flipped in the encoded bytes (never in
                   the delimiter).  CRC-16/CCITT has Hamming distance 4 at
                   these lengths, so every such frame is detectable.
``truncate``       the frame cut short at a random point; its delimiter is
                   kept, so the next frame is not damaged with it.
``garbage``        a burst of random bytes, ended by a delimiter, inserted
                   before the frame (which itself arrives intact).
``wrong_version``  the frame re-encoded with another version byte and a
                   valid CRC: only the version check can reject it.

``counts`` says how many frames were damaged each way and ``intact``
whether the last frame passed through untouched, so a test knows exactly
which frames a receiver may accept.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from cobs import cobs

from .protocol import CRC, FRAME_DELIMITER, HEADER, PROTOCOL_VERSION, crc16

KINDS = ("flip", "truncate", "garbage", "wrong_version")


@dataclass
class FrameCorruption:
    """Per-frame damage probabilities (their sum ≤ 1) and a seeded generator."""

    flip: float = 0.0
    truncate: float = 0.0
    garbage: float = 0.0
    wrong_version: float = 0.0
    seed: int = 0
    counts: dict[str, int] = field(default_factory=lambda: {kind: 0 for kind in KINDS})
    frames: int = 0
    intact: bool = True

    def __post_init__(self) -> None:
        probabilities = [getattr(self, kind) for kind in KINDS]
        for kind, p in zip(KINDS, probabilities, strict=True):
            if not (math.isfinite(p) and 0.0 <= p <= 1.0):
                raise ValueError(f"corruption probability {kind} must be in [0, 1], got {p!r}")
        if sum(probabilities) > 1.0 + 1e-12:
            raise ValueError(f"corruption probabilities sum to {sum(probabilities)} > 1")
        self._rng = np.random.default_rng(self.seed)

    @property
    def active(self) -> bool:
        return any(getattr(self, kind) > 0.0 for kind in KINDS)

    @property
    def damaged(self) -> int:
        """Frames that a receiver must reject (garbage leaves its frame intact)."""
        return self.counts["flip"] + self.counts["truncate"] + self.counts["wrong_version"]

    def corrupt(self, frame: bytes) -> bytes:
        """The bytes to send instead of ``frame`` (one encoded frame with its delimiter)."""
        self.frames += 1
        self.intact = True
        draw = self._rng.random()
        for kind in KINDS:
            p = getattr(self, kind)
            if draw < p:
                self.counts[kind] += 1
                self.intact = kind == "garbage"
                damage: Callable[[bytes], bytes] = getattr(self, f"_{kind}")
                return damage(frame)
            draw -= p
        return frame

    def _flip(self, frame: bytes) -> bytes:
        body = bytearray(frame[:-1])
        positions = self._rng.choice(
            len(body) * 8, size=int(self._rng.integers(1, 4)), replace=False
        )
        for position in positions:
            body[position // 8] ^= 1 << (position % 8)
        return bytes(body) + FRAME_DELIMITER

    def _truncate(self, frame: bytes) -> bytes:
        keep = int(self._rng.integers(1, len(frame) - 1))
        return frame[:keep] + FRAME_DELIMITER

    def _garbage(self, frame: bytes) -> bytes:
        burst = self._rng.integers(
            0, 256, size=int(self._rng.integers(1, 40)), dtype=np.uint8
        ).tobytes()
        return burst + FRAME_DELIMITER + frame

    def _wrong_version(self, frame: bytes) -> bytes:
        payload = bytearray(cobs.decode(frame[:-1]))
        payload[0] = (PROTOCOL_VERSION + 1 + int(self._rng.integers(0, 254))) % 256 or 2
        content = bytes(payload[: -CRC.size])
        assert len(content) >= HEADER.size
        encoded: bytes = cobs.encode(content + CRC.pack(crc16(content)))  # cobs has no types
        return encoded + FRAME_DELIMITER


class StreamCorruptor:
    """Applies a :class:`FrameCorruption` to a byte stream, frame by frame."""

    def __init__(self, corruption: FrameCorruption) -> None:
        self.corruption = corruption
        self._partial = bytearray()

    def __call__(self, data: bytes) -> bytes:
        self._partial += data
        out = bytearray()
        while True:
            end = self._partial.find(FRAME_DELIMITER)
            if end < 0:
                break
            frame = bytes(self._partial[: end + 1])
            del self._partial[: end + 1]
            out += self.corruption.corrupt(frame) if end > 0 else frame
        return bytes(out)
