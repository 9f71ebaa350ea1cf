"""The records of an MCAP file read into its scan: definitions, metadata and chunks.

:class:`RecordScanner` parses schema, channel, metadata and header records with the ``mcap``
library's record classes, and a chunk by checking its CRC over its *uncompressed* records,
walking their offsets with one ``struct`` call each and gathering the message headers (channel,
sequence, log and publish time) of the wanted topics with numpy.  Payloads stay in the
decompressed chunk buffers as (buffer, offset, length) — the CDR decoding happens later, in
bulk (:mod:`.cdr`).
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Container
from io import BytesIO

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.records import Channel, Header, Metadata, Schema

from .compression import decompress
from .errors import BagError
from .file_scan import ChannelInfo, FileScan, MessageTable
from .mcap_format import (
    CHANNEL,
    CHUNK_PREFIX,
    HEADER,
    LENGTH,
    MESSAGE,
    METADATA,
    RECORD_CRC_KEY,
    SCHEMA,
    U32,
    is_ours,
    legacy_record_checksum,
    seal_state,
)

#: The records :meth:`RecordScanner.record` reads (it passes over others, e.g. attachments).
RECORD_SCANNER_OPCODES = (SCHEMA, CHANNEL, METADATA, HEADER)
_ID = struct.Struct("<H")  # a schema's or channel's id, the first field of its record
#: A chunk is replaced by its kept payloads when they are less than this fraction of it (1/n).
_COMPACT_BELOW = 8


def _gather(buffer: np.ndarray, offsets: np.ndarray, dtype: str) -> np.ndarray:
    width = np.dtype(dtype).itemsize
    return buffer[offsets[:, None] + np.arange(width)].copy().view(dtype).reshape(-1)


class RecordScanner:
    """Reads the records of a file into its :class:`.file_scan.FileScan`: schemas, channels,
    metadata, the header, and chunks with their messages (kept for the wanted topics only)."""

    def __init__(self, scan: FileScan, topics: Container[str] | None) -> None:
        self.scan = scan
        self.topics = topics
        self.schemas: dict[int, Schema] = {}
        self.wanted: set[int] = set()
        self.tables: list[MessageTable] = []
        self.unverified_records = 0  # records outside chunks that only the data-section CRC covers
        self.orphans = 0  # messages of channels whose definition was lost (in a damaged chunk)
        self.counted: dict[int, int] = {}  # messages by channel of the chunk being read

    def record(self, opcode: int, body: memoryview, start: int = 0) -> None:
        """Read a schema, channel, metadata or header record (``body``: its bytes after opcode
        and length; ``start``: where the record starts in the file)."""
        if opcode in RECORD_SCANNER_OPCODES:
            if opcode in (SCHEMA, CHANNEL) and len(body) >= 2:
                # Every chunk repeats the definitions of its messages: one known is not read again.
                (record_id,) = _ID.unpack_from(body, 0)
                if record_id in (self.schemas if opcode == SCHEMA else self.scan.channels):
                    return
            stream = ReadDataStream(BytesIO(body.tobytes()))
            if opcode == SCHEMA:
                schema = Schema.read(stream)
                self.schemas[schema.id] = schema
            elif opcode == CHANNEL:
                self.channel(Channel.read(stream))
            elif opcode == METADATA:
                self.metadata(stream, body, start)
            else:
                header = Header.read(stream)
                self.scan.profile, self.scan.library = header.profile, header.library

    def metadata(self, stream: ReadDataStream, body: memoryview, start: int) -> None:
        """A metadata record: its seal checked (:func:`.mcap_format.seal_state`), else, in files
        of older writers, its entry-wise checksum; a record of ours with neither is noted in
        :attr:`.file_scan.FileScan.unsealed` (damage or legacy: decided once the file is read)."""
        seal = seal_state(body)
        try:
            metadata = Metadata.read(stream)
        except (struct.error, ValueError, EOFError, UnicodeDecodeError, McapError):
            if seal == "failed":
                raise DamagedRecord(
                    f"metadata record {_name_of(body)} fails its record_crc32: dropped"
                ) from None
            raise
        record = dict(metadata.metadata)
        stored = record.pop(RECORD_CRC_KEY, None)
        legacy = stored is not None and stored == legacy_record_checksum(metadata.name, record)
        if seal == "verified":
            self.scan.sealed_records += 1
        elif legacy:
            self.scan.legacy_records += 1
        elif seal == "failed" or stored is not None:
            raise DamagedRecord(
                f"metadata record {metadata.name!r} fails its record_crc32: dropped"
            )
        elif is_ours(metadata.name):
            self.unverified_records += 1
            self.scan.unsealed.append(
                (len(self.scan.metadata), metadata.name, start, start + 9 + len(body))
            )
        self.scan.metadata.append((metadata.name, record))

    def channel(self, channel: Channel) -> None:
        if channel.id in self.scan.channels:
            return
        schema = self.schemas.get(channel.schema_id)
        if schema is None and channel.schema_id != 0:
            # Its schema was in a damaged chunk: its messages cannot be decoded
            # (counted as orphans).
            return
        self.scan.channels[channel.id] = ChannelInfo(
            id=channel.id,
            topic=channel.topic,
            message_encoding=channel.message_encoding,
            metadata=dict(channel.metadata),
            schema_name=schema.name if schema else "",
            schema_encoding=schema.encoding if schema else "",
            schema_text=bytes(schema.data).decode("utf-8", errors="replace") if schema else "",
        )
        if self.topics is None or channel.topic in self.topics:
            self.wanted.add(channel.id)

    def messages(self, buffer_index: int, buffer: np.ndarray, positions: list[int]) -> None:
        """Message records at ``positions`` of ``buffer`` (record starts, opcode 0x05)."""
        if not positions:
            return
        start = np.asarray(positions, dtype=np.int64)
        length = _gather(buffer, start + 1, "<u8").astype(np.int64)
        channel = _gather(buffer, start + 9, "<u2")
        ids, counts = np.unique(channel, return_counts=True)
        for channel_id, count in zip(ids.tolist(), counts.tolist(), strict=True):
            self.counted[channel_id] = self.counted.get(channel_id, 0) + count
        self.orphans += int(
            np.count_nonzero(~np.isin(channel, np.fromiter(self.scan.channels, np.uint16)))
        )
        keep = np.isin(channel, np.fromiter(self.wanted, dtype=np.uint16, count=len(self.wanted)))
        if not keep.any():
            return
        start, length, channel = start[keep], length[keep], channel[keep]
        self.tables.append(
            MessageTable(
                channel=channel,
                sequence=_gather(buffer, start + 11, "<u4"),
                log_time=_gather(buffer, start + 15, "<u8").astype(np.int64),
                publish_time=_gather(buffer, start + 23, "<u8").astype(np.int64),
                buffer=np.full(len(start), buffer_index, dtype=np.int32),
                offset=start + 31,
                length=length - 22,
            )
        )

    def chunk(self, body: memoryview, crc_expected: bool) -> int:
        """Read a chunk; returns its message count (all topics).

        Raises:
            DamagedRecord: the chunk fails its CRC, does not decompress, or its records do not
            parse.
        """
        compression, records_start, records_length, size, crc = chunk_fields(body, len(body))
        try:
            payload = decompress(
                compression, body[records_start : records_start + records_length], size
            )
        except BagError as error:
            raise DamagedRecord(str(error)) from None
        except Exception as error:  # noqa: BLE001 - lz4/zstd raise their own types on a damaged frame
            raise DamagedRecord(
                f"it does not decompress ({type(error).__name__}: {error})"
            ) from None
        if len(payload) != size:
            raise DamagedRecord(f"it decompresses to {len(payload)} bytes, its header says {size}")
        if crc == 0:
            if crc_expected:
                raise DamagedRecord(
                    "its CRC is 0 (not computed) while the file's other chunks have one"
                )
        elif zlib.crc32(payload) != crc:
            raise DamagedRecord("CRC mismatch over its uncompressed records")
        tables, buffers = len(self.tables), len(self.scan.buffers)
        self.counted = {}
        try:
            count = self._chunk_records(payload)
        except (
            struct.error,
            ValueError,
            IndexError,
            KeyError,
            UnicodeDecodeError,
            EOFError,
            McapError,
        ) as error:
            # Only a chunk without a CRC can get here with bad records: roll its messages back.
            del self.tables[tables:]
            del self.scan.buffers[buffers:]
            raise DamagedRecord(
                f"its records do not parse ({type(error).__name__}: {error})"
            ) from None
        self._keep_kept_payloads(buffers, tables)
        self._count_channels()
        return count

    def _count_channels(self) -> None:
        """Add the messages counted by channel (of a chunk that was read) to the scan's."""
        counts = self.scan.channel_messages
        for channel_id, count in self.counted.items():
            counts[channel_id] = counts.get(channel_id, 0) + count
        self.counted = {}

    def _chunk_records(self, payload: bytes) -> int:
        buffer = np.frombuffer(payload, dtype=np.uint8)
        buffer_index = len(self.scan.buffers)
        self.scan.buffers.append(buffer)
        view = memoryview(payload)
        positions: list[int] = []
        append = positions.append
        unpack = LENGTH.unpack_from
        position, end = 0, len(payload)
        count = 0
        while position < end:
            opcode = payload[position]
            (length,) = unpack(view, position + 1)
            if position + 9 + length > end:
                raise ValueError(f"record at {position} runs past the chunk's end")
            if opcode == MESSAGE:
                append(position)
                count += 1
            elif opcode in (SCHEMA, CHANNEL):
                # A channel can arrive mid-file: its messages follow it.
                self.messages(buffer_index, buffer, positions)
                positions = []
                append = positions.append
                self.record(opcode, view[position + 9 : position + 9 + length])
            position += 9 + length
        self.messages(buffer_index, buffer, positions)
        return count

    def _keep_kept_payloads(self, buffer_index: int, first_table: int) -> None:
        """Keep of a chunk's buffer only what the wanted topics' messages need.

        A chunk none of whose messages is kept is let go; one whose kept payloads are a small
        part of it (one topic of many) is replaced by those payloads alone, so that reading a
        few topics of a bag holds about their own bytes, not every chunk they appear in.
        """
        tables = self.tables[first_table:]
        if not tables:
            del self.scan.buffers[buffer_index:]
            return
        buffer = self.scan.buffers[buffer_index]
        lengths = np.concatenate([t.length for t in tables])
        kept = int(lengths.sum())
        if kept * _COMPACT_BELOW > len(buffer) or (lengths < 0).any():
            return
        offsets = np.concatenate([t.offset for t in tables])
        starts = np.cumsum(lengths) - lengths
        self.scan.buffers[buffer_index] = buffer[
            np.repeat(offsets - starts, lengths) + np.arange(kept)
        ]
        first = 0
        for table in tables:
            table.offset = starts[first : first + len(table)]
            first += len(table)

    def loose_messages(self, buffer: np.ndarray, positions: list[int]) -> None:
        """Message records outside chunks, at ``positions`` of ``buffer`` (which is kept only
        when messages of it are).

        Raises:
            IndexError, ValueError: a record too short for a message header.
        """
        buffer_index, first_table = len(self.scan.buffers), len(self.tables)
        self.counted = {}
        self.messages(buffer_index, buffer, positions)
        self._count_channels()
        if len(self.tables) > first_table:
            self.scan.buffers.append(buffer)


def _name_of(body: memoryview) -> str:
    """The quoted name of the metadata record whose body is ``body``, as far as it reads."""
    (length,) = U32.unpack_from(body, 0) if len(body) >= 4 else (0,)
    name = bytes(body[4 : 4 + min(length, 64)]).decode(errors="replace")
    return repr(name) if 0 < length <= len(body) - 4 else f"{name!r}… (its name length is damaged)"


def chunk_fields(body: memoryview, length: int) -> tuple[str, int, int, int, int]:
    """(compression, records start, records length, uncompressed size, uncompressed CRC) of a
    chunk record whose body (``length`` bytes) starts with ``body``.

    ``body`` may be the body's first bytes only, as long as they hold its compression name.

    Raises:
        DamagedRecord: the compression name is not text, or the length fields disagree.
        struct.error: the body is too short for its fields.
    """
    _, _, size, crc = CHUNK_PREFIX.unpack_from(body, 0)
    (name_length,) = U32.unpack_from(body, 28)
    try:
        compression = bytes(body[32 : 32 + name_length]).decode()
    except UnicodeDecodeError:
        raise DamagedRecord("its compression name is not text") from None
    (records_length,) = LENGTH.unpack_from(body, 32 + name_length)
    records_start = 40 + name_length
    if records_start + records_length != length:
        raise DamagedRecord("its length fields disagree")
    return compression, records_start, records_length, size, crc


class DamagedRecord(Exception):
    """A record that failed its checksum or structure (the message says how)."""
