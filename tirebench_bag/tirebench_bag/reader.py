"""Read the records of MCAP files front to back, including files cut short.

A bag whose recorder was killed has no summary, no footer and no closing
magic; ``mcap``'s indexed reader and ``rosbags`` read nothing from it.  This
reader walks the records in file order itself, so that it:

- keeps every message of every *complete* chunk and stops cleanly at the
  first incomplete record, reporting how far it got;
- decompresses lz4, zstd (``backports.zstd``/``compression.zstd`` when the
  ``zstandard`` package is missing) and uncompressed chunks;
- does little Python work per message: the chunk's record offsets are
  walked with one ``struct`` call each, then the message headers (channel,
  sequence, log and publish time) are gathered with numpy, and payloads stay
  in the decompressed chunk buffers as (buffer, offset, length) — the CDR
  decoding happens later, in bulk (:mod:`.cdr`).

- verifies every checksum the file carries (MCAP spec, "Chunk", "Data End",
  "Footer"): each chunk's CRC-32 over its *uncompressed* records, the
  data-section CRC of the Data End record (every byte from the magic up to
  Data End), the summary CRC of the Footer (summary section and the footer's
  own fields), and the ``record_crc32`` entry tirebench puts into its own
  metadata records (:func:`record_checksum`: metadata records live outside
  chunks, so no chunk CRC covers them, and a file cut short has no Data End).
  A chunk that fails is not read; the walk goes on to every later record
  (:class:`Damage` says which chunk, its log-time range and how many messages
  were lost).  A record whose length or opcode is damaged is skipped by
  resynchronising on the next position where a plausible record starts
  (a chunk, metadata, message index or data end record whose length fields
  agree with each other).  Message indexes are never used for content: no CRC
  covers them (only the data-section CRC, as a whole).

Schema, channel and metadata records are parsed with the ``mcap`` library's
record classes.
"""

from __future__ import annotations

import re
import struct
import zlib
from collections.abc import Container, Mapping
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError  # EndOfFile: a record whose length field lies
from mcap.records import Channel, ChunkIndex, Header, Metadata, Schema

from .errors import BagError

MAGIC = b"\x89MCAP0\r\n"
_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK, _MESSAGE_INDEX = (
    0x01,
    0x02,
    0x03,
    0x04,
    0x05,
    0x06,
    0x07,
)
_CHUNK_INDEX, _ATTACHMENT, _STATISTICS, _METADATA, _METADATA_INDEX, _DATA_END = (
    0x08,
    0x09,
    0x0B,
    0x0C,
    0x0D,
    0x0F,
)
_DATA_SECTION = {
    _HEADER,
    _SCHEMA,
    _CHANNEL,
    _MESSAGE,
    _CHUNK,
    _MESSAGE_INDEX,
    _ATTACHMENT,
    _METADATA,
    _DATA_END,
}
_SYNC = re.compile(rb"[\x06\x07\x0c\x0f]")  # opcodes a resynchronisation may land on
_FOOTER_RECORD = struct.Struct(
    "<BQQQI"
)  # opcode, length (20), summary start, summary offset start, summary crc
RECORD_CRC_KEY = "record_crc32"
_LENGTH = struct.Struct("<Q")
_CHUNK_PREFIX = struct.Struct("<QQQI")  # start time, end time, uncompressed size, uncompressed crc


def _zstd_decompress(data: bytes, size: int) -> bytes:
    try:
        import zstandard

        return zstandard.decompress(data, size)
    except ImportError:
        pass
    try:
        from compression import zstd  # type: ignore[import-not-found]  # Python 3.14
    except ImportError:
        from backports import zstd
    decompressed: bytes = zstd.decompress(data)
    return decompressed


def decompress(compression: str, data: bytes | memoryview, size: int) -> bytes:
    """A chunk's records, decompressed.

    Raises:
        BagError: unknown compression.
    """
    if compression == "":
        return bytes(data)
    if compression == "lz4":
        import lz4.frame

        decompressed: bytes = lz4.frame.decompress(data)  # lz4 has no types
        return decompressed
    if compression == "zstd":
        return _zstd_decompress(bytes(data), size)
    raise BagError(f"chunk compression {compression!r} is not supported (lz4, zstd, none are)")


def record_checksum(name: str, record: Mapping[str, str]) -> str:
    """CRC-32 (decimal) of a metadata record's name and entries, ``record_crc32`` itself left out.

    Entries are taken in sorted key order, each as 4-byte little-endian
    lengths and UTF-8 bytes, so the value does not depend on map order.
    """
    crc = zlib.crc32(name.encode())
    for key in sorted(k for k in record if k != RECORD_CRC_KEY):
        for text in (key, record[key]):
            data = text.encode()
            crc = zlib.crc32(data, zlib.crc32(len(data).to_bytes(4, "little"), crc))
    return str(crc)


def _time(ns: int | None) -> str:
    if ns is None:
        return "?"
    import datetime as _dt

    try:
        return _dt.datetime.fromtimestamp(ns / 1e9, tz=_dt.UTC).strftime("%Y-%m-%d %H:%M:%S.%f")
    except (OverflowError, OSError, ValueError):
        return f"{ns} ns"


@dataclass
class Damage:
    """Something in a file that failed its checksum or its structure.

    Attributes:
        file: the file's name.
        what: ``chunk``, ``records`` (bytes skipped), ``metadata``, ``data section``, ``summary``.
        reason: why it is considered damaged.
        start, end: the damaged byte range.
        chunk: the chunk's number in the file (0-based), when known.
        log_start, log_end: the chunk's log-time range [ns] (from its header or the summary's
            chunk index; not covered by a CRC, so indicative).
        messages_lost: messages the damaged part held, when known (from the chunk's message
            indexes, which no CRC covers, or the summary's statistics).
        content: whether messages or metadata the tools use may be lost or wrong (False: the
            damage is in records that carry no data, e.g. message indexes or the summary).
    """

    file: str
    what: str
    reason: str
    start: int = 0
    end: int = 0
    chunk: int | None = None
    log_start: int | None = None
    log_end: int | None = None
    messages_lost: int | None = None
    content: bool = True

    def describe(self) -> str:
        if self.what == "chunk":
            chunk = self.chunk if self.chunk is not None else "?"
            where = f"{self.file} chunk {chunk} (bytes {self.start}-{self.end}"
            where += f", log time {_time(self.log_start)}-{_time(self.log_end)} UTC)"
        else:
            where = f"{self.file} {self.what} (bytes {self.start}-{self.end})"
        lost = ""
        if self.content:
            lost = (
                f"; {self.messages_lost} messages lost"
                if self.messages_lost is not None
                else "; messages lost: unknown"
            )
        return f"{where}: {self.reason}{lost}"


@dataclass
class ChannelInfo:
    """A channel with its schema."""

    id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]
    schema_name: str
    schema_encoding: str
    schema_text: str


@dataclass
class MessageTable:
    """Every kept message of one file, in file order, as arrays.

    ``buffer[i]`` indexes :attr:`FileScan.buffers`; the payload of message i
    is ``buffers[buffer[i]][offset[i]:offset[i] + length[i]]``.
    """

    channel: np.ndarray
    sequence: np.ndarray
    log_time: np.ndarray
    publish_time: np.ndarray
    buffer: np.ndarray
    offset: np.ndarray
    length: np.ndarray

    @classmethod
    def empty(cls) -> MessageTable:
        return cls(
            *(
                np.zeros(0, dtype=d)
                for d in (np.uint16, np.uint32, np.int64, np.int64, np.int32, np.int64, np.int64)
            )
        )

    def __len__(self) -> int:
        return len(self.channel)

    def select(self, mask: np.ndarray) -> MessageTable:
        return MessageTable(*(getattr(self, f)[mask] for f in self.__dataclass_fields__))

    @classmethod
    def concatenate(cls, tables: list[MessageTable]) -> MessageTable:
        if not tables:
            return cls.empty()
        return cls(
            *(np.concatenate([getattr(t, f) for t in tables]) for f in cls.__dataclass_fields__)
        )


@dataclass
class FileScan:
    """What one MCAP file held.

    Attributes:
        path: the file.
        complete: the file ends with a footer and the closing magic.
        chunks: complete chunks read.
        bytes_read: offset just past the last complete record.
        size: the file's size.
        error: why reading stopped early (None when complete).
        profile: the MCAP header's profile.
        channels: by channel id.
        metadata: MCAP metadata records (name, map), in file order.
        buffers: the decompressed chunks (and the file itself, buffer 0, for
            messages outside chunks), as uint8 arrays.
        messages: the kept messages (of the wanted topics), file order.
        damage: what failed a checksum or its structure (empty: every check passed).
        data_crc: ``verified``, ``failed``, ``absent`` (no Data End, or a CRC of 0).
        summary_crc: ``verified``, ``failed``, ``absent``.
        messages_read: messages of every topic in the intact chunks.
        messages_expected: the summary's message count (None unless its CRC verified).
        chunk_messages: messages (all topics) of each intact chunk, by chunk start offset.
    """

    path: Path
    complete: bool = False
    chunks: int = 0
    bytes_read: int = 0
    size: int = 0
    error: str | None = None
    profile: str = ""
    channels: dict[int, ChannelInfo] = field(default_factory=dict)
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    buffers: list[np.ndarray] = field(default_factory=list)
    messages: MessageTable = field(default_factory=MessageTable.empty)
    damage: list[Damage] = field(default_factory=list)
    data_crc: str = "absent"
    summary_crc: str = "absent"
    messages_read: int = 0
    messages_expected: int | None = None
    chunk_messages: dict[int, int] = field(default_factory=dict)

    @property
    def content_damage(self) -> list[Damage]:
        """Damage that loses or may falsify data (not only index or summary records)."""
        return [d for d in self.damage if d.content]

    @property
    def message_count(self) -> int:
        return len(self.messages)

    def payload(self, index: int) -> memoryview:
        """The CDR bytes of message ``index`` of :attr:`messages`."""
        m = self.messages
        start = int(m.offset[index])
        # ndarray.data: the array's buffer (a memoryview; numpy's 3.11 stubs lack __buffer__).
        return self.buffers[int(m.buffer[index])].data[start : start + int(m.length[index])]


def _gather(buffer: np.ndarray, offsets: np.ndarray, dtype: str) -> np.ndarray:
    width = np.dtype(dtype).itemsize
    return buffer[offsets[:, None] + np.arange(width)].copy().view(dtype).reshape(-1)


class _Scanner:
    def __init__(self, scan: FileScan, topics: Container[str] | None) -> None:
        self.scan = scan
        self.topics = topics
        self.schemas: dict[int, Schema] = {}
        self.wanted: set[int] = set()
        self.tables: list[MessageTable] = []
        self.unverified_records = 0  # records outside chunks that only the data-section CRC covers
        self.orphans = 0  # messages of channels whose definition was lost (in a damaged chunk)

    def record(self, opcode: int, body: memoryview) -> None:
        if opcode in (_SCHEMA, _CHANNEL, _METADATA, _HEADER):
            stream = ReadDataStream(BytesIO(body.tobytes()))
            if opcode == _SCHEMA:
                schema = Schema.read(stream)
                self.schemas[schema.id] = schema
            elif opcode == _CHANNEL:
                self.channel(Channel.read(stream))
            elif opcode == _METADATA:
                metadata = Metadata.read(stream)
                record = dict(metadata.metadata)
                stored = record.pop(RECORD_CRC_KEY, None)
                if stored is not None and stored != record_checksum(metadata.name, record):
                    raise _DamagedRecord(
                        f"metadata record {metadata.name!r} fails its record_crc32: dropped"
                    )
                if stored is None and metadata.name.startswith("tirebench"):
                    self.unverified_records += 1
                self.scan.metadata.append((metadata.name, record))
            else:
                self.scan.profile = Header.read(stream).profile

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
            _DamagedRecord: the chunk fails its CRC, does not decompress, or its records do not
            parse.
        """
        _, _, size, crc = _CHUNK_PREFIX.unpack_from(body, 0)
        (name_length,) = struct.unpack_from("<I", body, 28)
        try:
            compression = bytes(body[32 : 32 + name_length]).decode()
        except UnicodeDecodeError:
            raise _DamagedRecord("its compression name is not text") from None
        (records_length,) = _LENGTH.unpack_from(body, 32 + name_length)
        records_start = 40 + name_length
        if records_start + records_length != len(body):
            raise _DamagedRecord("its length fields disagree")
        try:
            payload = decompress(
                compression, body[records_start : records_start + records_length], size
            )
        except BagError as error:
            raise _DamagedRecord(str(error)) from None
        except Exception as error:  # noqa: BLE001 - lz4/zstd raise their own types on a damaged frame
            raise _DamagedRecord(
                f"it does not decompress ({type(error).__name__}: {error})"
            ) from None
        if len(payload) != size:
            raise _DamagedRecord(f"it decompresses to {len(payload)} bytes, its header says {size}")
        if crc == 0:
            if crc_expected:
                raise _DamagedRecord(
                    "its CRC is 0 (not computed) while the file's other chunks have one"
                )
        elif zlib.crc32(payload) != crc:
            raise _DamagedRecord("CRC mismatch over its uncompressed records")
        tables, buffers = len(self.tables), len(self.scan.buffers)
        try:
            return self._chunk_records(payload)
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
            raise _DamagedRecord(
                f"its records do not parse ({type(error).__name__}: {error})"
            ) from None

    def _chunk_records(self, payload: bytes) -> int:
        buffer = np.frombuffer(payload, dtype=np.uint8)
        buffer_index = len(self.scan.buffers)
        self.scan.buffers.append(buffer)
        view = memoryview(payload)
        positions: list[int] = []
        append = positions.append
        unpack = _LENGTH.unpack_from
        position, end = 0, len(payload)
        count = 0
        while position < end:
            opcode = payload[position]
            (length,) = unpack(view, position + 1)
            if position + 9 + length > end:
                raise ValueError(f"record at {position} runs past the chunk's end")
            if opcode == _MESSAGE:
                append(position)
                count += 1
            elif opcode in (_SCHEMA, _CHANNEL):
                # A channel can arrive mid-file: its messages follow it.
                self.messages(buffer_index, buffer, positions)
                positions = []
                append = positions.append
                self.record(opcode, view[position + 9 : position + 9 + length])
            position += 9 + length
        self.messages(buffer_index, buffer, positions)
        return count


class _DamagedRecord(Exception):
    """A record that failed its checksum or structure (the message says how)."""


def _plausible(data: bytes, view: memoryview, position: int, limit: int) -> bool:
    """Whether a record of the data section plausibly starts at ``position``: its opcode is one a
    resynchronisation looks for and its length fields agree with each other and the file."""
    if position + 9 > limit:
        return False
    opcode = data[position]
    (length,) = _LENGTH.unpack_from(view, position + 1)
    end = position + 9 + length
    if end > limit:
        return False
    body = position + 9
    if opcode == _CHUNK:
        if length < 40:
            return False
        (name_length,) = struct.unpack_from("<I", view, body + 28)
        if name_length > 4 or bytes(view[body + 32 : body + 32 + name_length]) not in (
            b"",
            b"lz4",
            b"zstd",
        ):
            return False
        (records_length,) = _LENGTH.unpack_from(view, body + 32 + name_length)
        return bool(40 + name_length + records_length == length)
    if opcode == _METADATA:
        if length < 8:
            return False
        (name_length,) = struct.unpack_from("<I", view, body)
        if name_length > 1024 or 8 + name_length > length:
            return False
        (map_length,) = struct.unpack_from("<I", view, body + 4 + name_length)
        return bool(8 + name_length + map_length == length)
    if opcode == _MESSAGE_INDEX:
        if length < 6:
            return False
        (records_length,) = struct.unpack_from("<I", view, body + 2)
        return bool(records_length + 6 == length and records_length % 16 == 0)
    if opcode == _DATA_END:
        return bool(length == 4)
    return False


def _resync(data: bytes, view: memoryview, position: int, limit: int) -> int | None:
    """The first plausible record start after ``position`` (None: there is none before
    ``limit``)."""
    for match in _SYNC.finditer(data, position + 1, limit):
        if _plausible(data, view, match.start(), limit):
            return match.start()
    return None


@dataclass
class _Summary:
    """What a verified footer and summary say."""

    start: int  # summary section start (the data section ends before it); 0: no summary
    crc: str  # verified / failed / absent
    chunks: list[ChunkIndex] = field(default_factory=list)  # by offset
    definitions: list[tuple[int, memoryview]] = field(
        default_factory=list
    )  # schema/channel records
    metadata_offsets: list[int] = field(default_factory=list)  # where the metadata records start
    message_count: int | None = None


def _read_summary(data: bytes, view: memoryview, path: Path) -> _Summary | None:
    """The footer at the end of the file and, if its CRC verifies, the summary's chunk indexes and
    statistics.  None when the file does not end with a footer and the magic."""
    from mcap.records import ChunkIndex, Statistics

    footer = len(data) - len(MAGIC) - _FOOTER_RECORD.size
    if footer < len(MAGIC) or data[-len(MAGIC) :] != MAGIC:
        return None
    opcode, length, summary_start, _offsets, crc = _FOOTER_RECORD.unpack_from(view, footer)
    if opcode != _FOOTER or length != 20 or summary_start > footer:
        return None
    covered_from = summary_start if summary_start else footer
    if crc == 0:
        state = "absent"
    else:
        state = (
            "verified"
            if zlib.crc32(view[covered_from : footer + _FOOTER_RECORD.size - 4]) == crc
            else "failed"
        )
    summary = _Summary(start=summary_start, crc=state)
    if state != "verified" or not summary_start:
        return summary
    position = summary_start
    try:
        while position < footer:
            opcode = data[position]
            (length,) = _LENGTH.unpack_from(view, position + 1)
            record = ReadDataStream(BytesIO(bytes(view[position + 9 : position + 9 + length])))
            if opcode == _CHUNK_INDEX:
                summary.chunks.append(ChunkIndex.read(record))
            elif opcode == _STATISTICS:
                summary.message_count = Statistics.read(record).message_count
            elif opcode == _METADATA_INDEX:
                (offset,) = _LENGTH.unpack_from(view, position + 9)
                summary.metadata_offsets.append(offset)
            elif opcode in (_SCHEMA, _CHANNEL):
                summary.definitions.append((opcode, view[position + 9 : position + 9 + length]))
            position += 9 + length
    except (struct.error, ValueError, EOFError, UnicodeDecodeError, McapError):
        return _Summary(
            start=summary_start, crc="failed"
        )  # a summary that verifies yet does not parse
    summary.chunks.sort(key=lambda c: c.chunk_start_offset)
    return summary


def _magic_damaged(data: bytes) -> bool:
    """The first 8 bytes differ from the magic by a few bits and a header record follows: a damaged
    magic, not another kind of file."""
    if len(data) < len(MAGIC) + 9 or data[len(MAGIC)] != _HEADER:
        return False
    return sum(bin(a ^ b).count("1") for a, b in zip(data[: len(MAGIC)], MAGIC, strict=True)) <= 4


class _Walk:
    """The front-to-back walk of one file's data section (see :func:`scan_mcap`)."""

    def __init__(
        self, scan: FileScan, scanner: _Scanner, data: bytes, summary: _Summary | None
    ) -> None:
        self.scan, self.scanner, self.data, self.summary = scan, scanner, data, summary
        self.view = memoryview(data)
        self.name = scan.path.name
        verified = summary is not None and summary.crc == "verified"
        self.limit = summary.start if summary and verified and summary.start else len(data)
        self.chunk_numbers = (
            {c.chunk_start_offset: i for i, c in enumerate(summary.chunks)}
            if summary and verified
            else {}
        )
        self.chunk_number = 0
        self.crc_expected = False
        self.lost_here: Damage | None = None  # the damaged chunk whose message indexes follow
        self.loose: list[int] = []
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
        data, view = self.data, self.view
        search = position
        while True:
            sync = _resync(data, view, search, self.limit)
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
        (length,) = _LENGTH.unpack_from(self.view, position + 1)
        if self.data[position] != _CHUNK:
            return False
        probe = _Scanner(FileScan(path=self.scan.path), None)
        try:
            probe.chunk(self.view[position + 9 : position + 9 + length], True)
        except _DamagedRecord:
            return False
        return True

    def run(self) -> None:
        data, view, scan = self.data, self.view, self.scan
        position = len(MAGIC)
        while True:
            if position + 9 > self.limit:
                if self.limit < len(data):
                    self.damaged(
                        "records",
                        "the data section ends without a Data End record",
                        position,
                        self.limit,
                        content=False,
                    )
                    return
                if position == len(data):
                    raise EOFError(f"file ends at byte {len(data)}, after its last complete record")
                raise EOFError(
                    f"file ends at byte {len(data)}, inside a record header at {position}"
                )
            opcode = data[position]
            (length,) = _LENGTH.unpack_from(view, position + 1)
            end = position + 9 + length
            if opcode not in _DATA_SECTION or end > self.limit:
                strict = opcode in _DATA_SECTION and end > len(data) and self.summary is None
                reason = (
                    f"file ends at byte {len(data)}, inside a record ending at {end}"
                    if strict
                    else f"record at byte {position} has a damaged opcode (0x{opcode:02x}) or "
                    f"length ({length})"
                )
                resumed = self.skip(position, reason, strict)
                if resumed is None:
                    return
                position = resumed
                continue
            body = view[position + 9 : end]
            try:
                if self.record(opcode, position, end, body):
                    return
            except _DamagedRecord as error:
                self.damaged("metadata", str(error), position, end)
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

    def record(self, opcode: int, position: int, end: int, body: memoryview) -> bool:
        """Handle one record; True at the Data End."""
        scan, scanner = self.scan, self.scanner
        if opcode == _CHUNK:
            number = self.chunk_numbers.get(position, self.chunk_number)
            self.chunk_number += 1
            start_time, end_time, _, crc = _CHUNK_PREFIX.unpack_from(body, 0)
            self.crc_expected = self.crc_expected or crc != 0
            try:
                count = scanner.chunk(body, self.crc_expected)
            except (_DamagedRecord, struct.error) as error:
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
        if opcode == _MESSAGE_INDEX:
            (records_length,) = struct.unpack_from("<I", body, 2)
            if records_length + 6 != len(body) or records_length % 16:
                # Not a message index (a damaged opcode, e.g. a chunk's 0x06 turned 0x07):
                # resynchronise.
                raise ValueError("its length fields disagree")
            if self.lost_here is not None:
                self.lost_here.messages_lost = (
                    self.lost_here.messages_lost or 0
                ) + records_length // 16
            return False
        self.lost_here = None
        if opcode == _MESSAGE:
            self.loose.append(position)
            scan.messages_read += 1
            scanner.unverified_records += 1
            return False
        if opcode == _DATA_END:
            self.data_end = position
            (crc,) = struct.unpack_from("<I", body, 0)
            if crc:
                scan.data_crc = "verified" if zlib.crc32(self.view[:position]) == crc else "failed"
            return True
        if opcode in (_SCHEMA, _CHANNEL):
            if self.loose and not self.chunk_number:
                scanner.messages(0, scan.buffers[0], self.loose)
                self.loose = []
            scanner.unverified_records += 1
        scanner.record(opcode, body)
        return False

    def finish(self) -> None:
        scan, summary = self.scan, self.summary
        if self.loose and self.chunk_number:
            # A chunked file keeps its messages in chunks (ours and rosbag2's do): a message record
            # outside them is a damaged opcode, not data.
            scan.messages_read -= len(self.loose)
            self.damaged(
                "records",
                f"{len(self.loose)} message records outside chunks in a chunked file (damaged "
                "opcodes): not used",
                self.loose[0],
                self.loose[-1],
                messages_lost=0,
            )
            self.loose = []
        try:
            self.scanner.messages(0, scan.buffers[0], self.loose)
        except (IndexError, ValueError) as error:
            self.damaged(
                "records",
                f"message records outside chunks do not parse ({error}): not used",
                self.loose[0],
                self.loose[-1],
            )
        if summary is not None and summary.crc == "verified":
            covered = [(d.start, d.end) for d in scan.damage]
            for number, index in enumerate(summary.chunks):
                offset = index.chunk_start_offset
                if offset in scan.chunk_messages or any(
                    a <= offset < max(b, a + 1) for a, b in covered
                ):
                    continue
                self.damaged(
                    "chunk",
                    "listed in the verified summary but not found in the data section (its "
                    "record header is damaged)",
                    offset,
                    offset + index.chunk_length,
                    chunk=number,
                    log_start=index.message_start_time,
                    log_end=index.message_end_time,
                )
        if scan.data_crc == "failed":
            own = not self.scanner.unverified_records
            explained = bool(scan.content_damage)
            self.damaged(
                "data section",
                "data-section CRC mismatch"
                + (
                    " (the damage above, and perhaps records that carry no data)"
                    if own and explained
                    else ": every chunk and tirebench record verifies on its own, so the damage is "
                    "in records that "
                    "carry no data (message indexes, ...)"
                    if own
                    else f": {self.scanner.unverified_records} records outside chunks have no "
                    "checksum of their own "
                    "and may be damaged"
                ),
                0,
                self.data_end or 0,
                content=not own,
            )
        if summary is not None:
            scan.summary_crc = summary.crc
            if summary.crc == "failed":
                self.damaged(
                    "summary",
                    "summary CRC mismatch (the summary is not used: the tools read the "
                    "data section)",
                    summary.start,
                    scan.size,
                    content=False,
                )
            if summary.crc == "verified":
                scan.messages_expected = summary.message_count
                for damage in scan.damage:
                    if damage.what != "records":
                        continue
                    inside = [
                        (i, c)
                        for i, c in enumerate(summary.chunks)
                        if damage.start <= c.chunk_start_offset < damage.end
                    ]
                    metadata = [
                        o for o in summary.metadata_offsets if damage.start <= o < damage.end
                    ]
                    if not inside and not metadata:
                        damage.content = False
                        damage.reason += (
                            " (per the verified summary it held no chunk and no metadata record)"
                        )
                    if inside:
                        damage.chunk = inside[0][0]
                        damage.log_start = min(c.message_start_time for _, c in inside)
                        damage.log_end = max(c.message_end_time for _, c in inside)
                        damage.reason += (
                            f" (it held chunk {inside[0][0]}"
                            if len(inside) == 1
                            else f" (it held chunks {inside[0][0]}-{inside[-1][0]}"
                        ) + " of the summary)"
        # A Data End without an intact footer: cut short while the summary was written (or a damaged
        # footer); not complete, and the truncation warning says so.
        if self.scanner.orphans:
            self.damaged(
                "channels",
                f"{self.scanner.orphans} messages of intact chunks belong to channels whose "
                "definition was in a damaged chunk: they cannot be decoded",
                0,
                0,
                messages_lost=self.scanner.orphans,
            )
        scan.complete = self.data_end is not None and summary is not None
        if scan.messages_expected is not None and scan.content_damage:
            lost = scan.messages_expected - scan.messages_read
            unknown = [d for d in scan.content_damage if d.what in ("chunk", "records")]
            if len(unknown) == 1 and lost >= 0:
                unknown[0].messages_lost = lost  # the verified statistics say it exactly


def scan_mcap(path: str | Path, topics: Container[str] | None = None) -> FileScan:
    """Read one MCAP file as far as it is intact, verifying its checksums (see module docstring).

    Args:
        path: the ``.mcap`` file.
        topics: keep messages of these topics only (None: all).

    Raises:
        BagError: the file is not an MCAP file at all, or cannot be read.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as error:
        raise BagError(f"{path}: cannot be read ({error.strerror or error})") from None
    scan = FileScan(path=path, size=len(data))
    if len(data) >= len(MAGIC) and not data.startswith(MAGIC):
        if not _magic_damaged(data):
            raise BagError(f"{path} is not an MCAP file (it does not start with the MCAP magic)")
        scan.damage.append(
            Damage(path.name, "magic", "the opening magic is damaged", 0, len(MAGIC), content=False)
        )
    scanner = _Scanner(scan, topics)
    scan.buffers.append(np.frombuffer(data, dtype=np.uint8))  # buffer 0: messages outside chunks
    view = memoryview(data)
    summary = _read_summary(data, view, path) if len(data) > 2 * len(MAGIC) else None
    if summary is not None and summary.crc == "verified":
        # The summary repeats every schema and channel: messages stay decodable even when the chunk
        # that first defined their channel is damaged.
        for opcode, body in summary.definitions:
            scanner.record(opcode, body)
    walk = _Walk(scan, scanner, data, summary)
    try:
        walk.run()
    except (
        EOFError,
        struct.error,
        ValueError,
        RuntimeError,
        OSError,
        BagError,
        McapError,
    ) as error:
        scan.error = f"{type(error).__name__}: {error}"
    walk.finish()
    scan.messages = MessageTable.concatenate(scanner.tables)
    if not scan.messages.channel.size:
        scan.messages = MessageTable.empty()
    if scan.complete:
        scan.bytes_read = scan.size
    return scan
