"""The front-to-back walk of one MCAP file's data section (see :mod:`.reader`).

:class:`Walk` reads record after record from a :class:`.file_source.FileSource`: chunks through
the :class:`.record_scanner.RecordScanner` (a chunk that fails is not read, and the walk goes on),
message indexes to count what a damaged chunk lost, the Data End with its data-section CRC.  A
record whose length or opcode is damaged is skipped by resynchronising (:mod:`.resync`); a file
cut short stops the walk at its last complete record.  Each record is read when it is reached
(a chunk's body only once its length fields agree), so memory is about one chunk.  What the whole
file says at the end — summary, statistics, orphaned messages — is :mod:`.walk_findings`.
"""

from __future__ import annotations

import struct

import numpy as np
from mcap.exceptions import McapError

from .damage import Damage
from .file_scan import FileScan
from .file_source import FileSource
from .mcap_format import (
    CHANNEL,
    CHUNK,
    CHUNK_PREFIX,
    DATA_END,
    DATA_SECTION,
    LENGTH,
    MAGIC,
    MESSAGE,
    MESSAGE_INDEX,
    MESSAGE_PREFIX,
    SCHEMA,
    U32,
)
from .record_scanner import RECORD_SCANNER_OPCODES, DamagedRecord, RecordScanner, chunk_fields
from .resync import resync
from .summary import Summary

#: Bytes of a chunk's body read first: its fixed fields and any compression name it can have.
_CHUNK_HEAD = 1024


class Walk:
    """The walk of one file's data section (see module docstring)."""

    def __init__(
        self, scan: FileScan, scanner: RecordScanner, source: FileSource, summary: Summary | None
    ) -> None:
        self.scan, self.scanner, self.source, self.summary = scan, scanner, source, summary
        self.name = scan.path.name
        verified = summary is not None and summary.crc == "verified"
        self.limit = summary.start if summary and verified and summary.start else source.size
        self.chunk_numbers = (
            {c.chunk_start_offset: i for i, c in enumerate(summary.chunks)}
            if summary and verified
            else {}
        )
        self.chunk_number = 0
        self.crc_expected = False
        self.lost_here: Damage | None = None  # the damaged chunk whose message indexes follow
        self.loose: list[tuple[int, int]] = []  # message records outside chunks: start, length
        self.data_end: int | None = None

    def damaged(
        self,
        what: str,
        reason: str,
        start: int,
        end: int,
        *,
        chunk: int | None = None,
        log_start: int | None = None,
        log_end: int | None = None,
        messages_lost: int | None = None,
        content: bool = True,
    ) -> Damage:
        damage = Damage(
            self.name,
            what,
            reason,
            start,
            end,
            chunk=chunk,
            log_start=log_start,
            log_end=log_end,
            messages_lost=messages_lost,
            content=content,
        )
        self.scan.damage.append(damage)
        return damage

    def skip(self, position: int, reason: str, strict: bool = False) -> int | None:
        """Resynchronise after a damaged record at ``position``; returns where to go on (None:
        stop).

        ``strict``: the file may simply end inside this record (cut short); then only a later
        chunk whose CRC verifies counts as a resynchronisation point.
        """
        search = position
        while True:
            sync = resync(self.source, search, self.limit)
            if sync is None or not strict or self._verifies(sync):
                break
            search = sync
        if sync is None:
            if strict:
                raise EOFError(reason)
            hint = self.summary.start if self.summary is not None else 0
            in_summary = bool(hint) and position >= hint
            self.damaged(
                "records",
                f"{reason}; nothing readable follows up to the end of the data section",
                position,
                self.limit,
                content=not in_summary,
            )
            return None
        self.damaged("records", f"{reason}; skipped to the next intact record", position, sync)
        return sync

    def _verifies(self, position: int) -> bool:
        (length,) = self.source.unpack(LENGTH, position + 1)
        if self.source.byte(position) != CHUNK:
            return False
        probe = RecordScanner(FileScan(path=self.scan.path), None)
        try:
            probe.chunk(self.source.read(position + 9, length), True)
        except DamagedRecord:
            return False
        return True

    def run(self) -> None:
        source, scan = self.source, self.scan
        size = source.size
        position = len(MAGIC)
        while True:
            source.consume(position)  # every byte before this record: the data-section CRC's
            if position + 9 > self.limit:
                if self.limit < size:
                    self.damaged(
                        "records",
                        "the data section ends without a Data End record",
                        position,
                        self.limit,
                        content=False,
                    )
                    return
                if position == size:
                    raise EOFError(f"file ends at byte {size}, after its last complete record")
                raise EOFError(f"file ends at byte {size}, inside a record header at {position}")
            opcode = source.byte(position)
            (length,) = source.unpack(LENGTH, position + 1)
            end = position + 9 + length
            if opcode not in DATA_SECTION or end > self.limit:
                strict = opcode in DATA_SECTION and end > size and self.summary is None
                reason = (
                    f"file ends at byte {size}, inside a record ending at {end}"
                    if strict
                    else f"record at byte {position} has a damaged opcode (0x{opcode:02x}) or "
                    f"length ({length})"
                )
                resumed = self.skip(position, reason, strict)
                if resumed is None:
                    return
                position = resumed
                continue
            try:
                if self.record(opcode, position, end):
                    return
            except DamagedRecord as error:
                self.damaged("metadata", str(error), position, end, messages_lost=0)
            except (
                struct.error,
                ValueError,
                EOFError,
                UnicodeDecodeError,
                IndexError,
                McapError,
            ) as error:
                resumed = self.skip(
                    position,
                    f"record 0x{opcode:02x} at byte {position} does not parse "
                    f"({type(error).__name__}: {error})",
                )
                if resumed is None:
                    return
                position = resumed
                continue
            position = end
            scan.bytes_read = end

    def record(self, opcode: int, position: int, end: int) -> bool:
        """Handle the record ``[position, end)``; True at the Data End."""
        scan, scanner, source = self.scan, self.scanner, self.source
        length = end - position - 9
        if opcode == CHUNK:
            number = self.chunk_numbers.get(position, self.chunk_number)
            self.chunk_number += 1
            start_time, end_time, _, crc = CHUNK_PREFIX.unpack_from(
                bytes(source.read(position + 9, min(length, CHUNK_PREFIX.size)))
            )
            self.crc_expected = self.crc_expected or crc != 0
            try:
                count = scanner.chunk(self._chunk_body(position + 9, length), self.crc_expected)
            except (DamagedRecord, struct.error) as error:
                self.lost_here = self.damaged(
                    "chunk",
                    str(error),
                    position,
                    end,
                    chunk=number,
                    log_start=start_time,
                    log_end=end_time,
                )
                return False
            scan.chunks += 1
            scan.messages_read += count
            scan.chunk_messages[position] = count
            self.lost_here = None
            return False
        if opcode == MESSAGE_INDEX:
            (records_length,) = U32.unpack_from(source.read(position + 9, min(length, 6)), 2)
            if records_length + 6 != length or records_length % 16:
                # Not a message index (a damaged opcode, e.g. a chunk's 0x06 turned 0x07):
                # resynchronise.
                raise ValueError("its length fields disagree")
            if self.lost_here is not None:
                self.lost_here.messages_lost = (
                    self.lost_here.messages_lost or 0
                ) + records_length // 16
            return False
        self.lost_here = None
        if opcode == MESSAGE:
            self.loose.append((position, length))
            scan.messages_read += 1
            scanner.unverified_records += 1
            return False
        if opcode == DATA_END:
            self.data_end = position
            (crc,) = U32.unpack_from(source.read(position + 9, min(length, 4)), 0)
            if crc:
                scan.data_crc = "verified" if source.prefix_crc(position) == crc else "failed"
            return True
        if opcode in (SCHEMA, CHANNEL):
            if self.loose and not self.chunk_number:
                self.flush_loose()
            scanner.unverified_records += 1
        if opcode in RECORD_SCANNER_OPCODES:
            scanner.record(opcode, source.read(position + 9, length), position)
        return False

    def _chunk_body(self, start: int, length: int) -> memoryview:
        """The body of the chunk record that starts at ``start``; a chunk whose length fields
        disagree is refused from its first bytes (a damaged length is not read whole)."""
        if length > _CHUNK_HEAD:
            head = bytes(self.source.read(start, _CHUNK_HEAD))  # a copy: the window may move
            (name_length,) = U32.unpack_from(head, 28)
            if 40 + name_length <= len(head):
                chunk_fields(memoryview(head), length)
        return self.source.read(start, length)

    def flush_loose(self) -> None:
        """Hand the message records outside chunks met so far to the scanner, their bytes read
        now (they are kept as long as the scan if messages of them are).

        Raises:
            IndexError, ValueError: a record too short for a message header.
        """
        if not self.loose:
            return
        size = self.source.size
        if any(start + MESSAGE_PREFIX.size > size for start, _ in self.loose):
            # A record too short for its own header at the very end of the file: read over the
            # file's bytes, so that it fails as it does there.
            buffer = self.source.pread(0, size)
            positions = [start for start, _ in self.loose]
        else:
            parts, positions, offset = [], [], 0
            for start, length in self.loose:
                # The record, or the 31 bytes a message header has (a damaged length < 22).
                part = bytes(self.source.read(start, max(9 + length, MESSAGE_PREFIX.size)))
                parts.append(part)
                positions.append(offset)
                offset += len(part)
            buffer = b"".join(parts)
        self.scanner.loose_messages(np.frombuffer(buffer, dtype=np.uint8), positions)
        self.loose = []
