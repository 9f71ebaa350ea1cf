"""Bulk decoding of CDR-serialized ROS 2 messages into numpy arrays.

A ROS 2 message on the wire (and in a bag) is a 4-byte encapsulation header
followed by the fields in declaration order, each primitive aligned to its
own size (at most 8 in classic CDR/XCDR1, at most 4 in XCDR2) relative to the
end of that header; a string is a uint32 length (counting its NUL), the
bytes and the NUL; a sequence is a uint32 count and its elements.

The tirebench messages have one variable part, ``header.frame_id``.  All
messages of one topic with the same byte length and the same string and
sequence lengths share one *layout*: the byte offset of every primitive
field.  :func:`probe_layout` reads that layout off one message;
:func:`decode_messages` groups a topic's messages by length, checks that
every message of a group has the probe's length fields (vectorised), and
views the whole group as one numpy structured array — no Python work per
message.  Messages that break the pattern are probed again on their own.

Supported: primitives (not ``wstring``), strings, nested messages, fixed
arrays and sequences of any of these.  Anything else raises
:class:`UnsupportedLayout`; callers fall back to a per-message decoder.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .message_definitions import MessageDefinition, normalize_type_name

_PRIMITIVES: dict[str, tuple[str, int]] = {
    "bool": ("?", 1),
    "byte": ("u1", 1),
    "char": ("u1", 1),
    "int8": ("i1", 1),
    "uint8": ("u1", 1),
    "int16": ("i2", 2),
    "uint16": ("u2", 2),
    "int32": ("i4", 4),
    "uint32": ("u4", 4),
    "int64": ("i8", 8),
    "uint64": ("u8", 8),
    "float32": ("f4", 4),
    "float64": ("f8", 8),
}
_HEADER_SIZE = 4
# Encapsulation kinds (second byte of the header): (little endian, largest alignment).
_ENCAPSULATIONS = {0x00: (False, 8), 0x01: (True, 8), 0x06: (False, 4), 0x07: (True, 4)}


class UnsupportedLayout(ValueError):
    """The message cannot be decoded by layout (type or encapsulation not supported)."""


@dataclass(frozen=True)
class CdrLayout:
    """Where every field of one message sits.

    Attributes:
        length: total byte length of the message (header and padding included).
        encapsulation: the first two bytes (encapsulation kind).
        numeric: (field path, byte offset, numpy format with byte order).
        strings: (field path, offset of the first character, characters without the NUL).
        counts: (byte offset, value) of every uint32 string length / sequence count:
            another message has this layout only if it has these values.
    """

    length: int
    encapsulation: bytes
    numeric: tuple[tuple[str, int, str], ...]
    strings: tuple[tuple[str, int, int], ...]
    counts: tuple[tuple[int, int], ...]

    def offset_of(self, path: str) -> tuple[int, str]:
        """Byte offset and numpy format of a numeric field."""
        for name, offset, fmt in self.numeric:
            if name == path:
                return offset, fmt
        raise KeyError(f"no numeric field {path!r} in this layout")

    def matches(self, data: bytes | memoryview) -> bool:
        """True when ``data`` has this layout (same length, encapsulation and length fields)."""
        if len(data) != self.length or bytes(data[:2]) != self.encapsulation:
            return False
        order = "<" if _ENCAPSULATIONS[self.encapsulation[1]][0] else ">"
        return all(
            struct.unpack_from(order + "I", data, offset)[0] == value
            for offset, value in self.counts
        )


def probe_layout(
    definitions: dict[str, MessageDefinition], type_name: str, data: bytes | memoryview
) -> CdrLayout:
    """The layout of one serialized message of ``type_name``.

    Raises:
        UnsupportedLayout: unknown encapsulation, ``wstring`` field, or the
            data ends before the definition does.
    """
    if len(data) < _HEADER_SIZE:
        raise UnsupportedLayout(f"{len(data)}-byte message is shorter than the CDR header")
    kind = data[1]
    if data[0] != 0 or kind not in _ENCAPSULATIONS:
        raise UnsupportedLayout(f"CDR encapsulation 0x{data[0]:02x}{kind:02x} is not supported")
    little, max_align = _ENCAPSULATIONS[kind]
    order = "<" if little else ">"
    numeric: list[tuple[str, int, str]] = []
    strings: list[tuple[str, int, int]] = []
    counts: list[tuple[int, int]] = []
    position = _HEADER_SIZE
    size = len(data)

    def align(alignment: int) -> None:
        nonlocal position
        alignment = min(alignment, max_align)
        position += (-(position - _HEADER_SIZE)) % alignment

    def read_count() -> int:
        nonlocal position
        align(4)
        if position + 4 > size:
            raise UnsupportedLayout(f"message ends at byte {size} inside a length field")
        value: int = struct.unpack_from(order + "I", data, position)[0]
        counts.append((position, value))
        position += 4
        return value

    def value(type_name_: str, path: str) -> None:
        nonlocal position
        if type_name_ == "string":
            length = read_count()
            if length == 0 or position + length > size:
                raise UnsupportedLayout(f"string {path} has an invalid length {length}")
            strings.append((path, position, length - 1))
            position += length
        elif type_name_ == "wstring":
            raise UnsupportedLayout(f"wstring field {path} is not supported")
        elif type_name_ in _PRIMITIVES:
            fmt, width = _PRIMITIVES[type_name_]
            align(width)
            if position + width > size:
                raise UnsupportedLayout(f"message ends at byte {size} before field {path}")
            numeric.append((path, position, (order if width > 1 else "|") + fmt))
            position += width
        else:
            walk(definitions[type_name_], path + ".")

    def walk(definition: MessageDefinition, prefix: str) -> None:
        for field in definition.fields:
            path = prefix + field.name
            if field.array is None:
                value(field.type_name, path)
            else:
                count = field.length if field.array == "fixed" else read_count()
                for index in range(count):
                    value(field.type_name, f"{path}[{index}]")

    root = normalize_type_name(type_name)
    if root not in definitions:
        raise UnsupportedLayout(f"no definition for {root}")
    try:
        walk(definitions[root], "")
    except KeyError as error:
        raise UnsupportedLayout(f"no definition for nested type {error}") from error
    return CdrLayout(size, bytes(data[:2]), tuple(numeric), tuple(strings), tuple(counts))


def empty_fields(
    definitions: dict[str, MessageDefinition], type_name: str
) -> dict[str, np.ndarray]:
    """The field arrays of no message of ``type_name``: every field a layout would give (sequences
    left out: their length is per message), each empty, of its type."""
    out: dict[str, np.ndarray] = {}

    def walk(definition: MessageDefinition, prefix: str) -> None:
        for field in definition.fields:
            if field.array == "sequence":
                continue
            paths = (
                [f"{prefix}{field.name}[{i}]" for i in range(field.length)]
                if field.array == "fixed"
                else [prefix + field.name]
            )
            for path in paths:
                if field.type_name in _PRIMITIVES:
                    out[path] = np.zeros(0, dtype=_PRIMITIVES[field.type_name][0])
                elif field.type_name in ("string", "wstring"):
                    out[path] = np.zeros(0, dtype="<U1")
                elif field.type_name in definitions:
                    walk(definitions[field.type_name], path + ".")

    root = normalize_type_name(type_name)
    if root in definitions:
        walk(definitions[root], "")
    return out


def _structured_dtype(layout: CdrLayout) -> np.dtype:
    names = [name for name, _, _ in layout.numeric]
    formats = [fmt for _, _, fmt in layout.numeric]
    offsets = [offset for _, offset, _ in layout.numeric]
    for name, offset, length in layout.strings:
        if length > 0:
            names.append(name)
            formats.append(f"S{length}")
            offsets.append(offset)
    return np.dtype(
        {"names": names, "formats": formats, "offsets": offsets, "itemsize": layout.length}
    )


def _group_values(layout: CdrLayout, rows: np.ndarray) -> dict[str, np.ndarray]:
    """Field arrays of a (n, length) uint8 block of messages that all have ``layout``."""
    block = np.ascontiguousarray(rows).view(_structured_dtype(layout)).reshape(-1)
    out: dict[str, np.ndarray] = {}
    for name, _, fmt in layout.numeric:
        out[name] = block[name].astype(np.dtype(fmt).newbyteorder("="))
    for name, _, length in layout.strings:
        if length > 0:
            out[name] = np.char.decode(block[name], "utf-8", errors="replace")
        else:
            out[name] = np.full(len(block), "", dtype="<U1")
    return out


def _rows_matching(layout: CdrLayout, rows: np.ndarray) -> np.ndarray:
    ok = np.all(rows[:, :2] == np.frombuffer(layout.encapsulation, np.uint8), axis=1)
    order = "<" if _ENCAPSULATIONS[layout.encapsulation[1]][0] else ">"
    for offset, value in layout.counts:
        field = np.ascontiguousarray(rows[:, offset : offset + 4]).view(order + "u4").reshape(-1)
        ok &= field == value
    matches: np.ndarray = ok
    return matches


def decode_block(
    definitions: dict[str, MessageDefinition], type_name: str, block: np.ndarray
) -> list[tuple[np.ndarray, dict[str, np.ndarray]]]:
    """Decode an (n, length) uint8 block of messages of one byte length.

    Returns (row indices, field arrays) per layout found in the block.

    Raises:
        UnsupportedLayout: a message cannot be decoded by layout.
    """
    pieces: list[tuple[np.ndarray, dict[str, np.ndarray]]] = []
    remaining = np.arange(len(block))
    while remaining.size:
        layout = probe_layout(definitions, type_name, block[remaining[0]].tobytes())
        ok = _rows_matching(layout, block[remaining])
        pieces.append((remaining[ok], _group_values(layout, block[remaining[ok]])))
        remaining = remaining[~ok]
    return pieces


def merge_pieces(
    count: int, pieces: list[tuple[np.ndarray, dict[str, np.ndarray]]]
) -> dict[str, np.ndarray]:
    """One array per field over ``count`` messages from decoded pieces (indices into 0..count-1).

    A field present in some messages only (sequences of varying length) is
    float64 with NaN where absent (a string field: ``''``).
    """
    if len(pieces) == 1 and len(pieces[0][0]) == count:
        indices, values = pieces[0]
        if np.array_equal(indices, np.arange(count)):
            return values
        order = np.empty(count, dtype=np.int64)
        order[indices] = np.arange(count)
        return {name: array[order] for name, array in values.items()}
    names: list[str] = []
    for _, values in pieces:
        names += [n for n in values if n not in names]
    result: dict[str, np.ndarray] = {}
    for name in names:
        present = [values[name] for _, values in pieces if name in values]
        dtype = np.result_type(*present)
        if dtype.kind in "US" or all(name in values for _, values in pieces):
            column = np.zeros(count, dtype=dtype)  # strings: '' where absent
        else:
            column = np.full(count, np.nan)
        for indices, values in pieces:
            if name in values:
                column[indices] = values[name]
        result[name] = column
    return result


def decode_messages(
    definitions: dict[str, MessageDefinition],
    type_name: str,
    messages: Sequence[bytes | memoryview],
) -> dict[str, np.ndarray]:
    """Every field of every message, as one array per field path (``header.stamp.sec``, ...).

    Arrays keep the message order (see :func:`merge_pieces` for fields some
    messages lack).

    Raises:
        UnsupportedLayout: a message cannot be decoded by layout.
    """
    count = len(messages)
    if count == 0:
        return {}
    lengths = np.fromiter((len(m) for m in messages), dtype=np.int64, count=count)
    pieces: list[tuple[np.ndarray, dict[str, np.ndarray]]] = []
    for length in np.unique(lengths):
        indices = np.flatnonzero(lengths == length)
        block = np.frombuffer(b"".join(messages[int(i)] for i in indices), dtype=np.uint8).reshape(
            len(indices), int(length)
        )
        pieces += [
            (indices[rows], values) for rows, values in decode_block(definitions, type_name, block)
        ]
    return merge_pieces(count, pieces)


class FieldReader:
    """Reads one numeric field out of single serialized messages, fast.

    The recorder uses it for the ``step`` and header stamp of each message it
    receives; layouts are cached by message length and re-probed when a
    message's length fields differ.
    """

    def __init__(
        self, definitions: dict[str, MessageDefinition], type_name: str, paths: Sequence[str]
    ) -> None:
        self.definitions = definitions
        self.type_name = type_name
        self.paths = tuple(paths)
        self._cache: dict[int, tuple[CdrLayout, tuple[tuple[int, str], ...]]] = {}

    def read(self, data: bytes | memoryview) -> tuple[float | int, ...] | None:
        """The fields' values, or ``None`` when the message cannot be read by layout."""
        entry = self._cache.get(len(data))
        if entry is None or not entry[0].matches(data):
            try:
                layout = probe_layout(self.definitions, self.type_name, data)
                located = tuple(layout.offset_of(p) for p in self.paths)
            except (UnsupportedLayout, KeyError):
                return None
            entry = (layout, tuple((offset, _struct_format(fmt)) for offset, fmt in located))
            self._cache[len(data)] = entry
        return tuple(struct.unpack_from(fmt, data, offset)[0] for offset, fmt in entry[1])


def _struct_format(numpy_format: str) -> str:
    order = {"<": "<", ">": ">", "|": "<"}[numpy_format[0]]
    code = {
        "?": "?",
        "u1": "B",
        "i1": "b",
        "i2": "h",
        "u2": "H",
        "i4": "i",
        "u4": "I",
        "i8": "q",
        "u8": "Q",
        "f4": "f",
        "f8": "d",
    }[numpy_format[1:]]
    return order + code
