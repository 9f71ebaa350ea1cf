"""The footer and summary section of an MCAP file, as far as its summary CRC vouches for them.

The reader (:mod:`.reader`) never takes content from the summary — it reads the data section —
but a verified summary says where the data section ends, which chunks it holds (the chunk
indexes), how many messages it has (the statistics), where its metadata records are, and repeats
every schema and channel, so that messages stay decodable when the chunk that first defined
their channel is damaged.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from io import BytesIO

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.records import ChunkIndex, Statistics

from .file_source import FileSource
from .mcap_format import (
    CHANNEL,
    CHUNK_INDEX,
    FOOTER,
    FOOTER_RECORD,
    LENGTH,
    MAGIC,
    METADATA_INDEX,
    SCHEMA,
    STATISTICS,
)


@dataclass
class Summary:
    """What a footer and, if its CRC verifies, the summary say."""

    start: int  # summary section start (the data section ends before it); 0: no summary
    crc: str  # verified / failed / absent
    chunks: list[ChunkIndex] = field(default_factory=list)  # by offset
    definitions: list[tuple[int, memoryview]] = field(
        default_factory=list
    )  # schema/channel records
    metadata_offsets: list[int] = field(default_factory=list)  # where the metadata records start
    message_count: int | None = None


def read_summary(source: FileSource) -> Summary | None:
    """The footer at the end of the file and, if its CRC verifies, the summary's chunk indexes and
    statistics.  None when the file does not end with a footer and the magic.

    Only a verified summary section is read into memory: the CRC is taken a window at a time,
    since a damaged footer may point anywhere into the file.
    """
    size = source.size
    footer = size - len(MAGIC) - FOOTER_RECORD.size
    if footer < len(MAGIC) or source.pread(size - len(MAGIC), len(MAGIC)) != MAGIC:
        return None
    opcode, length, summary_start, _offsets, crc = FOOTER_RECORD.unpack(
        source.pread(footer, FOOTER_RECORD.size)
    )
    if opcode != FOOTER or length != 20 or summary_start > footer:
        return None
    covered_from = summary_start if summary_start else footer
    if crc == 0:
        state = "absent"
    else:
        covered = source.crc_range(covered_from, footer + FOOTER_RECORD.size - 4)
        state = "verified" if covered == crc else "failed"
    summary = Summary(start=summary_start, crc=state)
    if state != "verified" or not summary_start:
        return summary
    try:
        _read_records(summary, memoryview(source.pread(summary_start, size - summary_start)))
    except (struct.error, ValueError, EOFError, UnicodeDecodeError, McapError):
        return Summary(
            start=summary_start, crc="failed"
        )  # a summary that verifies yet does not parse
    summary.chunks.sort(key=lambda c: c.chunk_start_offset)
    return summary


def _read_records(summary: Summary, view: memoryview) -> None:
    """The summary section's records from ``view`` (it, the footer and the closing magic)."""
    position, end = 0, len(view) - len(MAGIC) - FOOTER_RECORD.size
    while position < end:
        opcode = view[position]
        (length,) = LENGTH.unpack_from(view, position + 1)
        record = ReadDataStream(BytesIO(bytes(view[position + 9 : position + 9 + length])))
        if opcode == CHUNK_INDEX:
            summary.chunks.append(ChunkIndex.read(record))
        elif opcode == STATISTICS:
            summary.message_count = Statistics.read(record).message_count
        elif opcode == METADATA_INDEX:
            (offset,) = LENGTH.unpack_from(view, position + 9)
            summary.metadata_offsets.append(offset)
        elif opcode in (SCHEMA, CHANNEL):
            summary.definitions.append((opcode, view[position + 9 : position + 9 + length]))
        position += 9 + length
