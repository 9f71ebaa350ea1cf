"""``int()`` and ``float()`` of values whose type nothing declares (YAML documents, ``rosbags``
messages), with the built-ins' own errors for what is not a number.

A decoded value is typed ``object``; these narrow it to what the built-in accepts and otherwise
raise the :class:`TypeError` the built-in itself would, so a caller's error handling and messages
do not depend on whether the check happened here or inside ``int``/``float``.
"""

from __future__ import annotations

from typing import SupportsFloat, SupportsIndex, SupportsInt


def integer(value: object) -> int:
    """``int(value)``: a string, bytes or a number."""
    if isinstance(value, str | bytes | bytearray | SupportsInt | SupportsIndex):
        return int(value)
    kind = type(value).__name__
    raise TypeError(
        f"int() argument must be a string, a bytes-like object or a real number, not {kind!r}"
    )


def real(value: object) -> float:
    """``float(value)``: a string or a number."""
    if isinstance(value, str | bytes | bytearray | SupportsFloat | SupportsIndex):
        return float(value)
    kind = type(value).__name__
    raise TypeError(f"float() argument must be a string or a real number, not {kind!r}")
