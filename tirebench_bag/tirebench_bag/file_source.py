"""One file read by byte position through a bounded window, with a running CRC of its prefix.

The MCAP reader (:mod:`.reader`) walks a file front to back and looks a little ahead or back
when it resynchronises after damage; it never needs the whole file at once.  :class:`FileSource`
gives it the bytes at a position — out of one window of at least :data:`WINDOW` bytes that
moves along with the reads, so that many small records cost one system call — and keeps the
CRC-32 of the bytes from the start of the file up to the position the walk has consumed (the
data-section CRC of the MCAP Data End record covers every byte before that record).  Memory is
the window (or the one record read, when it is larger) plus whatever the caller keeps.

Reads past the end of the file come back short, as slicing the file's bytes would;
:meth:`FileSource.unpack` fails there with :func:`struct.unpack_from`'s own error for a buffer of
the file's size, so that what a damaged file is reported with does not depend on the window.
"""

from __future__ import annotations

import os
import re
import struct
import zlib
from collections.abc import Iterator
from typing import BinaryIO

#: Bytes read at least at once (the window): many small records, a part of a typical chunk.
WINDOW = 1 << 16


class ReadFailure(Exception):
    """The operating system could not read the file (an I/O error, not damage in it)."""

    def __init__(self, error: OSError) -> None:
        self.error = error
        super().__init__(str(error))


class FileSource:
    """The bytes of an open file by position (see module docstring).

    Args:
        stream: the file, open for binary reading; its size is taken now.
    """

    def __init__(self, stream: BinaryIO) -> None:
        self._fd = stream.fileno()
        try:
            self.size = os.fstat(self._fd).st_size
        except OSError as error:
            raise ReadFailure(error) from None
        self._window = b""
        self._window_start = 0
        self._crc = 0
        self._crc_end = 0

    def pread(self, position: int, count: int) -> bytes:
        """The bytes ``[position, position + count)`` (fewer at the end of the file), bypassing the
        window: for parts the caller keeps."""
        count = max(0, min(count, self.size - position))
        parts: list[bytes] = []
        try:
            while count > 0:
                part = os.pread(self._fd, count, position)
                if not part:
                    break  # the file shrank while it was read: what is there is all there is
                parts.append(part)
                position += len(part)
                count -= len(part)
        except OSError as error:
            raise ReadFailure(error) from None
        return parts[0] if len(parts) == 1 else b"".join(parts)

    def read(self, position: int, count: int) -> memoryview:
        """The bytes ``[position, position + count)`` (fewer at the end of the file), out of the
        window; valid as long as the caller holds the view."""
        end = min(position + count, self.size)
        start = position - self._window_start
        if start < 0 or end > self._window_start + len(self._window):
            self._window = b""  # let the old window go before the new one is read
            self._window = self.pread(position, max(count, WINDOW))
            self._window_start = position
            start = 0
        return memoryview(self._window)[start : start + max(0, end - position)]

    def byte(self, position: int) -> int:
        """The byte at ``position`` (IndexError past the end, as indexing the file's bytes)."""
        if not 0 <= position < self.size:
            raise IndexError("index out of range")
        return self.read(position, 1)[0]

    def unpack(self, form: struct.Struct, position: int) -> tuple[int, ...]:
        """``form.unpack_from(<the file's bytes>, position)``, its error included."""
        if position + form.size > self.size:
            raise struct.error(
                f"unpack_from requires a buffer of at least {position + form.size} bytes for "
                f"unpacking {form.size} bytes at offset {position} (actual buffer size is "
                f"{self.size})"
            )
        values: tuple[int, ...] = form.unpack_from(self.read(position, form.size))
        return values

    def find(self, pattern: re.Pattern[bytes], start: int, end: int) -> Iterator[int]:
        """Where a one-byte ``pattern`` matches in ``[start, end)``, in order."""
        position = start
        while position < end:
            block = self.read(position, min(WINDOW, end - position))
            if not block:
                return
            for match in pattern.finditer(block):
                yield position + match.start()
            position += len(block)

    def crc_range(self, start: int, end: int) -> int:
        """CRC-32 of the bytes ``[start, end)``, read a window at a time (nothing kept)."""
        crc = 0
        for block in self._blocks(start, end):
            crc = zlib.crc32(block, crc)
        return crc

    def consume(self, end: int) -> None:
        """The walk is done with every byte before ``end``: extend the prefix CRC to it."""
        for block in self._blocks(self._crc_end, end):
            self._crc = zlib.crc32(block, self._crc)
        self._crc_end = max(self._crc_end, end)

    def prefix_crc(self, end: int) -> int:
        """CRC-32 of the bytes ``[0, end)``."""
        if end < self._crc_end:
            return self.crc_range(0, end)
        self.consume(end)
        return self._crc

    def _blocks(self, start: int, end: int) -> Iterator[memoryview]:
        """``[start, end)`` (clamped to the file) in pieces: from the window where it has them,
        else read (without moving the window)."""
        end = min(end, self.size)
        window_end = self._window_start + len(self._window)
        while start < end:
            if self._window_start <= start < window_end:
                stop = min(end, window_end)
                yield memoryview(self._window)[
                    start - self._window_start : stop - self._window_start
                ]
            else:
                stop = min(end, start + WINDOW)
                if self._window_start > start:
                    stop = min(stop, self._window_start)
                yield memoryview(self.pread(start, stop - start))
            start = stop
