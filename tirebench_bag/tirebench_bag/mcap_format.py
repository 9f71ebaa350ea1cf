"""The parts of the MCAP format the reader and writer here rely on (MCAP specification, "Records").

Every record is an opcode byte, a little-endian uint64 length and that many bytes; a file is the
magic, the data section (header, records, Data End), the summary section, the footer and the
magic again.  Besides the format's own CRCs (chunk, data section, summary), tirebench seals its own
metadata records: metadata records live outside chunks, so no chunk CRC covers them, and a file cut
short has no Data End.

A sealed record (:func:`sealed_entries`, :func:`seal_state`) ends with the entry ``record_crc32``
whose value is 8 hex digits: the CRC-32 of every byte of the record before them — opcode, record
length, name and its length, the map's length, every key and value with their lengths, and the
``record_crc32`` key itself.  The seal sits at a fixed place (the record's last 8 bytes, after
:data:`SEAL_TRAILER`), so a reader finds it without parsing the record: no damaged length can
hide it.  Which files seal their records is said by the MCAP header's ``library``
(:data:`SEALING_LIBRARY`, :func:`writer_seals`): there a tirebench record without a seal is
damage.  Files of older writers carry the entry-wise :func:`legacy_record_checksum` (or none).
"""

from __future__ import annotations

import re
import struct
import zlib
from collections.abc import Mapping

MAGIC = b"\x89MCAP0\r\n"
HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK, MESSAGE_INDEX = (
    0x01,
    0x02,
    0x03,
    0x04,
    0x05,
    0x06,
    0x07,
)
CHUNK_INDEX, ATTACHMENT, STATISTICS, METADATA, METADATA_INDEX, DATA_END = (
    0x08,
    0x09,
    0x0B,
    0x0C,
    0x0D,
    0x0F,
)
#: The opcodes of records that belong to the data section.
DATA_SECTION = {
    HEADER,
    SCHEMA,
    CHANNEL,
    MESSAGE,
    CHUNK,
    MESSAGE_INDEX,
    ATTACHMENT,
    METADATA,
    DATA_END,
}
#: The opcodes a resynchronisation after a damaged record may land on.
SYNC = re.compile(rb"[\x06\x07\x0c\x0f]")
#: opcode, length (20), summary start, summary offset start, summary crc
FOOTER_RECORD = struct.Struct("<BQQQI")
LENGTH = struct.Struct("<Q")
U32 = struct.Struct("<I")
#: A chunk's start time, end time, uncompressed size, uncompressed crc.
CHUNK_PREFIX = struct.Struct("<QQQI")
#: A message record up to its payload: opcode, record length, channel, sequence, log time,
#: publish time (31 bytes).
MESSAGE_PREFIX = struct.Struct("<BQHIQQ")

RECORD_CRC_KEY = "record_crc32"
#: The MCAP header ``library`` of writers that seal every tirebench metadata record (followed by
#: the ``mcap`` library's name); older tirebench writers wrote ``tirebench_bag writer
#: (mcap-python)``.
SEALING_LIBRARY = "tirebench_bag writer 2"
#: What ends a sealed record: the key's length, the key, the value's length (8); then the value.
SEAL_TRAILER = U32.pack(len(RECORD_CRC_KEY)) + RECORD_CRC_KEY.encode() + U32.pack(8)
_SEAL_LENGTH = len(SEAL_TRAILER) + 8
_HEX_DIGITS = frozenset(b"0123456789abcdef")


def writer_seals(library: str) -> bool:
    """Whether a file whose MCAP header names ``library`` seals its tirebench records."""
    return library.startswith(SEALING_LIBRARY + " ") or library == SEALING_LIBRARY


def is_ours(name: str) -> bool:
    """Whether a metadata record is one of tirebench's own (sealed by its writer)."""
    return name.startswith("tirebench")


def _encoded_string(text: str) -> bytes:
    data = text.encode()
    return U32.pack(len(data)) + data


def metadata_record_bytes(name: str, entries: Mapping[str, str]) -> bytes:
    """A metadata record as the ``mcap`` library writes it (``Metadata.write``): opcode, length,
    name, the map's byte length and the entries in their order."""
    body = b"".join(_encoded_string(k) + _encoded_string(v) for k, v in entries.items())
    record = _encoded_string(name) + U32.pack(len(body)) + body
    return bytes([METADATA]) + LENGTH.pack(len(record)) + record


def sealed_entries(name: str, record: Mapping[str, str]) -> dict[str, str]:
    """``record``'s entries (a ``record_crc32`` in it left out) followed by the seal, the entry
    ``record_crc32`` with the CRC-32 of the whole record encoding before its value (module
    docstring), in the order the ``mcap`` library writes them."""
    entries = {str(k): str(v) for k, v in record.items() if k != RECORD_CRC_KEY}
    entries[RECORD_CRC_KEY] = "0" * 8
    encoded = metadata_record_bytes(name, entries)
    entries[RECORD_CRC_KEY] = f"{zlib.crc32(encoded[:-8]):08x}"
    return entries


def seal_state(body: bytes | memoryview) -> str:
    """``verified``, ``failed`` or ``absent``: the seal of the metadata record whose body (the
    bytes after opcode and length) is ``body``, found by its place, not by parsing the record."""
    if len(body) < _SEAL_LENGTH + 8 or bytes(body[-_SEAL_LENGTH:-8]) != SEAL_TRAILER:
        return "absent"
    digits = bytes(body[-8:])
    if not set(digits) <= _HEX_DIGITS:
        return "failed"
    crc = zlib.crc32(body[:-8], zlib.crc32(bytes([METADATA]) + LENGTH.pack(len(body))))
    return "verified" if crc == int(digits, 16) else "failed"


def legacy_record_checksum(name: str, record: Mapping[str, str]) -> str:
    """The ``record_crc32`` of files written before sealing: CRC-32 (decimal) of a metadata
    record's name and entries, ``record_crc32`` itself left out.

    Entries are taken in sorted key order, each as 4-byte little-endian lengths and UTF-8 bytes.
    It leaves the record's own length fields out, so a damaged length prefix that makes a value
    swallow the ``record_crc32`` entry looks like a record without one: why records are sealed.
    """
    crc = zlib.crc32(name.encode())
    for key in sorted(k for k in record if k != RECORD_CRC_KEY):
        for text in (key, record[key]):
            data = text.encode()
            crc = zlib.crc32(data, zlib.crc32(len(data).to_bytes(4, "little"), crc))
    return str(crc)
