"""Bit flips aimed at each kind of record of an intact bag (the fault corpus's ``aimed`` cases).

:func:`record_ranges` walks an intact MCAP file by the format alone (MCAP specification,
"Records"; independent of the reader under test) and returns, per kind, the byte ranges it
occupies:

- data section: ``header``, ``chunk_header`` (a chunk's opcode, length and fixed fields up to
  its records), ``chunk_data`` (its compressed records), ``message_index``, ``metadata``
  (tirebench's metadata records), ``metadata_lengths`` (only the length prefixes inside them:
  name, map, every key and value), ``metadata_other`` (the ``rosbag2`` record), ``data_end``;
- inside uncompressed chunks: ``chunk_schema``, ``chunk_channel``;
- summary section: ``summary_schema``, ``summary_channel``, ``statistics``, ``chunk_index``,
  ``metadata_index``, ``summary_offset``; then ``footer`` (the footer and the closing magic).

:func:`aimed_cases` writes, for each kind the file has, ``seeds`` copies of the bag each with one
bit flipped at a random place of that kind (``metadata_yaml``: in the bag's ``metadata.yaml``).
"""

from __future__ import annotations

import random
import struct
from collections.abc import Callable
from pathlib import Path

MAGIC = b"\x89MCAP0\r\n"
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_DATA_KINDS = {0x01: "header", 0x07: "message_index", 0x0F: "data_end"}
_SUMMARY_KINDS = {
    0x03: "summary_schema",
    0x04: "summary_channel",
    0x0B: "statistics",
    0x08: "chunk_index",
    0x0D: "metadata_index",
    0x0E: "summary_offset",
}
_CHUNK_KINDS = {0x03: "chunk_schema", 0x04: "chunk_channel"}

Ranges = dict[str, list[tuple[int, int]]]


def _metadata_lengths(data: bytes, body: int, end: int) -> list[tuple[int, int]]:
    """The u32 length prefixes of a metadata record whose body is ``data[body:end]``."""
    out = [(body, body + 4)]
    (name_length,) = _U32.unpack_from(data, body)
    position = body + 4 + name_length
    out.append((position, position + 4))
    position += 4
    while position + 4 <= end:
        (length,) = _U32.unpack_from(data, position)
        out.append((position, position + 4))
        position += 4 + length
    return out


def _chunk(data: bytes, start: int, end: int, ranges: Ranges) -> None:
    body = start + 9
    (name_length,) = _U32.unpack_from(data, body + 28)
    compression = data[body + 32 : body + 32 + name_length]
    records = body + 40 + name_length
    ranges.setdefault("chunk_header", []).append((start, records))
    ranges.setdefault("chunk_data", []).append((records, end))
    if compression:
        return
    position = records
    while position + 9 <= end:
        opcode = data[position]
        (length,) = _U64.unpack_from(data, position + 1)
        if opcode in _CHUNK_KINDS:
            ranges.setdefault(_CHUNK_KINDS[opcode], []).append((position, position + 9 + length))
        position += 9 + length


def record_ranges(data: bytes) -> Ranges:
    """Byte ranges of an intact MCAP file's records, by kind (module docstring)."""
    ranges: Ranges = {}
    footer = len(data) - len(MAGIC) - 29
    (summary_start,) = _U64.unpack_from(data, footer + 9)
    position = len(MAGIC)
    while position + 9 <= footer:
        opcode = data[position]
        (length,) = _U64.unpack_from(data, position + 1)
        end = position + 9 + length
        if opcode == 0x06:
            _chunk(data, position, end, ranges)
        elif opcode == 0x0C:
            (name_length,) = _U32.unpack_from(data, position + 9)
            name = data[position + 13 : position + 13 + name_length]
            if not name.startswith(b"tirebench"):
                ranges.setdefault("metadata_other", []).append((position, end))
                position = end
                continue
            ranges.setdefault("metadata", []).append((position, end))
            ranges.setdefault("metadata_lengths", []).extend(
                _metadata_lengths(data, position + 9, end)
            )
        else:
            kind = (
                _SUMMARY_KINDS if summary_start and position >= summary_start else _DATA_KINDS
            ).get(opcode)
            if kind is not None:
                ranges.setdefault(kind, []).append((position, end))
        position = end
    ranges["footer"] = [(footer, len(data))]
    return ranges


def _flip_in(data: bytes, ranges: list[tuple[int, int]], rng: random.Random) -> tuple[bytes, int]:
    """``data`` with one bit flipped at a random byte of ``ranges`` (chosen by size)."""
    total = sum(end - start for start, end in ranges)
    offset = rng.randrange(total)
    for start, end in ranges:
        if offset < end - start:
            position = start + offset
            break
        offset -= end - start
    out = bytearray(data)
    out[position] ^= 1 << rng.randrange(8)
    return bytes(out), position


def aimed_cases(
    bag: Path,
    out: Path,
    seeds: int,
    seed: int,
    copy: Callable[..., Path],
    case: Callable[[str, str, str, str], object],
    label: str = "",
) -> list[object]:
    """The aimed cases of ``bag`` (module docstring), each written with ``copy(bag, target,
    data)`` and described by ``case(name, kind, path, detail)``; ``label`` goes into the names."""
    source = next(iter(sorted(bag.glob("*.mcap"))))
    data = source.read_bytes()
    ranges = record_ranges(data)
    cases = []
    for kind in sorted(ranges):
        for index in range(seeds):
            rng = random.Random(f"{seed}-{label}-{kind}-{index}")
            damaged, position = _flip_in(data, ranges[kind], rng)
            name = f"aimed{label}_{kind}_seed{index}"
            path = copy(bag, out / name, damaged)
            cases.append(case(name, "aimed", str(path), f"one bit flipped in {kind} at {position}"))
    text = (bag / "metadata.yaml").read_bytes() if (bag / "metadata.yaml").exists() else b""
    for index in range(seeds if text else 0):
        rng = random.Random(f"{seed}-{label}-metadata_yaml-{index}")
        name = f"aimed{label}_metadata_yaml_seed{index}"
        path = copy(bag, out / name)
        yaml_text = (path / "metadata.yaml").read_bytes()
        flipped, position = _flip_in(yaml_text, [(0, len(yaml_text))], rng)
        (path / "metadata.yaml").write_bytes(flipped)
        cases.append(
            case(name, "aimed", str(path), f"one bit flipped in metadata.yaml at {position}")
        )
    return cases
