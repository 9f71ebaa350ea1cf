"""Finding the next intact record after a damaged one, and telling a damaged magic from another
kind of file.

A record whose length or opcode is damaged is skipped by resynchronising on the next position
where a plausible record starts: a chunk, metadata, message index or data end record whose
length fields agree with each other and with the file.
"""

from __future__ import annotations

from .file_source import FileSource
from .mcap_format import CHUNK, DATA_END, HEADER, LENGTH, MAGIC, MESSAGE_INDEX, METADATA, SYNC, U32


def plausible(source: FileSource, position: int, limit: int) -> bool:
    """Whether a record of the data section plausibly starts at ``position``: its opcode is one a
    resynchronisation looks for and its length fields agree with each other and the file."""
    if position + 9 > limit:
        return False
    opcode = source.byte(position)
    (length,) = source.unpack(LENGTH, position + 1)
    end = position + 9 + length
    if end > limit:
        return False
    body = position + 9
    if opcode == CHUNK:
        if length < 40:
            return False
        (name_length,) = source.unpack(U32, body + 28)
        if name_length > 4 or bytes(source.read(body + 32, name_length)) not in (
            b"",
            b"lz4",
            b"zstd",
        ):
            return False
        (records_length,) = source.unpack(LENGTH, body + 32 + name_length)
        return bool(40 + name_length + records_length == length)
    if opcode == METADATA:
        if length < 8:
            return False
        (name_length,) = source.unpack(U32, body)
        if name_length > 1024 or 8 + name_length > length:
            return False
        (map_length,) = source.unpack(U32, body + 4 + name_length)
        return bool(8 + name_length + map_length == length)
    if opcode == MESSAGE_INDEX:
        if length < 6:
            return False
        (records_length,) = source.unpack(U32, body + 2)
        return bool(records_length + 6 == length and records_length % 16 == 0)
    if opcode == DATA_END:
        return bool(length == 4)
    return False


def resync(source: FileSource, position: int, limit: int) -> int | None:
    """The first plausible record start after ``position`` (None: there is none before
    ``limit``)."""
    for candidate in source.find(SYNC, position + 1, limit):
        if plausible(source, candidate, limit):
            return candidate
    return None


def magic_damaged(head: bytes) -> bool:
    """The first 8 bytes (of ``head``, the file's first 17 or all of a shorter file) differ from
    the magic by a few bits and a header record follows: a damaged magic, not another kind of
    file."""
    if len(head) < len(MAGIC) + 9 or head[len(MAGIC)] != HEADER:
        return False
    return sum(bin(a ^ b).count("1") for a, b in zip(head[: len(MAGIC)], MAGIC, strict=True)) <= 4
