"""Arithmetic of the device's mod-2³² counters: encoder counts, sample and sequence numbers.

The bench's encoders and the device's sample and sequence numbers are unsigned
32-bit counters that wrap; the sensor models, the velocity estimators and the
link protocol all take differences of them, so the arithmetic lives here, once,
below all three.
"""

from __future__ import annotations

#: 2³²: every counter the device reports wraps at this value.
UINT32_MODULUS = 1 << 32


def sequence_is_newer(candidate: int, reference: int) -> bool:
    """Serial-number arithmetic mod 2³² (RFC 1982): ``candidate`` is after ``reference``."""
    difference = (candidate - reference) % UINT32_MODULUS
    return 0 < difference < (UINT32_MODULUS >> 1)


def counter_delta(current: int, previous: int) -> int:
    """Signed difference of two mod-2³² counters, in [−2³¹, 2³¹)."""
    difference = (current - previous) % UINT32_MODULUS
    return difference - UINT32_MODULUS if difference >= (UINT32_MODULUS >> 1) else difference
