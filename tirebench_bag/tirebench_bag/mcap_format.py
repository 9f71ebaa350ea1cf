"""The parts of the MCAP format the reader and writer here rely on (MCAP specification, "Records").

Every record is an opcode byte, a little-endian uint64 length and that many bytes; a file is the
magic, the data section (header, records, Data End), the summary section, the footer and the
magic again.  Besides the format's own CRCs (chunk, data section, summary), tirebench puts a
``record_crc32`` entry into its own metadata records (:func:`record_checksum`): metadata records
live outside chunks, so no chunk CRC covers them, and a file cut short has no Data End.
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
