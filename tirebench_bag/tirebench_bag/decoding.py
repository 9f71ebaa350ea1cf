"""Messages decoded into numpy arrays, one per field, per topic.

The messages of one topic across a bag's files (:class:`Gathered`) are decoded in bulk, one block
of equally long messages at a time (:func:`.cdr.decode_block`), with a per-message fallback
through ``rosbags`` (:func:`_decode_generic`) for types that are not of fixed layout; the result
is a :class:`TopicData`, in log-time order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .cdr import UnsupportedLayout, decode_block, empty_fields, merge_pieces
from .errors import BagError
from .file_scan import ChannelInfo, FileScan, MessageTable
from .message_definitions import message_typestore, normalize_type_name, parse_schema
from .qos import QosProfileRecord, parse_qos_profiles
from .scalars import real


@dataclass
class TopicData:
    """The messages of one topic as arrays (message order: log time).

    Attributes:
        name: topic name.
        type_name: ``pkg/msg/Type``.
        log_time: receive times [ns since the epoch] (int64).
        publish_time: the messages' own stamps as recorded [ns] (int64).
        fields: field path → array, one entry per message.
        offered_qos_profiles: the publishers' QoS as stored in the bag.
        type_hash: RIHS01 type hash as stored ('' if none).
        definition: the ``ros2msg`` schema text.
    """

    name: str
    type_name: str
    log_time: np.ndarray
    publish_time: np.ndarray
    fields: dict[str, np.ndarray]
    offered_qos_profiles: list[QosProfileRecord] = field(default_factory=list)
    type_hash: str = ""
    definition: str = ""

    def __len__(self) -> int:
        return len(self.log_time)

    def __getitem__(self, path: str) -> np.ndarray:
        try:
            return self.fields[path]
        except KeyError:
            raise KeyError(
                f"topic {self.name} ({self.type_name}) has no field {path!r}; "
                f"it has: {', '.join(self.fields)}"
            ) from None

    def __contains__(self, path: str) -> bool:
        return path in self.fields

    @property
    def stamp(self) -> np.ndarray:
        """``header.stamp`` (or a Clock's ``clock``) in seconds, float64."""
        for prefix in ("header.stamp", "clock"):
            if f"{prefix}.sec" in self.fields:
                return (
                    self.fields[f"{prefix}.sec"].astype(np.float64)
                    + self.fields[f"{prefix}.nanosec"] * 1e-9
                )
        raise KeyError(f"topic {self.name} ({self.type_name}) has no header stamp")


def _flatten(value: object, prefix: str, out: dict[str, object]) -> None:
    if hasattr(value, "__dataclass_fields__"):
        for name in value.__dataclass_fields__:
            _flatten(getattr(value, name), f"{prefix}{name}.", out)
    elif isinstance(value, np.ndarray) or isinstance(value, (list, tuple)):
        for index, item in enumerate(value):
            _flatten(item, f"{prefix[:-1]}[{index}].", out)
    else:
        out[prefix[:-1]] = value


def _decode_generic(
    type_name: str, definition: str, messages: list[memoryview]
) -> dict[str, np.ndarray]:
    """Per-message decoding through ``rosbags`` (messages that are not of fixed layout)."""
    store = message_typestore(type_name, definition)
    rows: list[dict[str, object]] = []
    for data in messages:
        row: dict[str, object] = {}
        _flatten(store.deserialize_cdr(bytes(data), type_name), "", row)
        rows.append(row)
    names: list[str] = []
    for row in rows:
        names += [n for n in row if n not in names]
    columns: dict[str, np.ndarray] = {}
    for name in names:
        values = [row.get(name) for row in rows]
        if all(isinstance(v, str) for v in values):
            columns[name] = np.array(values, dtype=str)
        elif all(isinstance(v, (bool, np.bool_)) for v in values):
            columns[name] = np.array(values, dtype=bool)
        elif all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in values):
            columns[name] = np.array(values, dtype=np.int64)
        else:
            columns[name] = np.array(
                [np.nan if v is None or isinstance(v, str) else real(v) for v in values]
            )
    return columns


@dataclass
class Gathered:
    """One topic's messages across files: (scan, its rows of this topic) per file."""

    channel: ChannelInfo
    pieces: list[tuple[FileScan, MessageTable]] = field(default_factory=list)

    def __len__(self) -> int:
        return sum(len(table) for _, table in self.pieces)

    def column(self, name: str) -> np.ndarray:
        return (
            np.concatenate([getattr(t, name) for _, t in self.pieces])
            if self.pieces
            else np.zeros(0, np.int64)
        )

    def payloads(self) -> list[memoryview]:
        out = []
        for scan, table in self.pieces:
            for buffer, offset, length in zip(
                table.buffer.tolist(), table.offset.tolist(), table.length.tolist(), strict=True
            ):
                out.append(memoryview(scan.buffers[buffer])[offset : offset + length])
        return out

    def blocks(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(message indices, (n, length) uint8 rows) per byte length, gathered from the chunk
        buffers."""
        out: list[tuple[np.ndarray, np.ndarray]] = []
        base = 0
        for scan, table in self.pieces:
            for length in np.unique(table.length):
                selected = np.flatnonzero(table.length == length)
                parts = []
                for buffer in np.unique(table.buffer[selected]):
                    rows = selected[table.buffer[selected] == buffer]
                    gather = table.offset[rows][:, None] + np.arange(int(length))
                    parts.append((rows, scan.buffers[int(buffer)][gather]))
                out.append(
                    (
                        base + np.concatenate([r for r, _ in parts]),
                        np.concatenate([b for _, b in parts]),
                    )
                )
            base += len(table)
        return out


def decode_fields(gathered: Gathered) -> dict[str, np.ndarray]:
    """Field path → array of one topic's messages (bulk, else per message through rosbags)."""
    channel = gathered.channel
    type_name = normalize_type_name(channel.schema_name)
    count = len(gathered)
    if count == 0:
        # A topic whose messages were all lost (or never sent) still has its fields: empty.
        try:
            return empty_fields(parse_schema(type_name, channel.schema_text), type_name)
        except ValueError:
            return {}
    if channel.schema_encoding != "ros2msg":
        raise BagError(
            f"type {type_name}: schema encoding {channel.schema_encoding!r} is not supported "
            "(ros2msg is)"
        )
    try:
        definitions = parse_schema(type_name, channel.schema_text)
        pieces = []
        for indices, block in gathered.blocks():
            pieces += [
                (indices[rows], values)
                for rows, values in decode_block(definitions, type_name, block)
            ]
        return merge_pieces(count, pieces)
    except (UnsupportedLayout, ValueError):
        return _decode_generic(type_name, channel.schema_text, gathered.payloads())


def gather(scans: list[FileScan]) -> dict[str, Gathered]:
    """Every topic of the scanned files with its kept messages, by topic name."""
    by_topic: dict[str, Gathered] = {}
    for scan in scans:
        ids_of: dict[str, list[int]] = {}
        for channel_id, channel in scan.channels.items():
            by_topic.setdefault(channel.topic, Gathered(channel))
            ids_of.setdefault(channel.topic, []).append(channel_id)
        for topic, ids in ids_of.items():
            mask = np.isin(scan.messages.channel, ids)
            if mask.any():
                by_topic[topic].pieces.append((scan, scan.messages.select(mask)))
    return by_topic


def topic_data(name: str, gathered: Gathered) -> TopicData:
    """One topic's messages decoded, in log-time order."""
    channel = gathered.channel
    type_name = normalize_type_name(channel.schema_name)
    log_time = gathered.column("log_time")
    publish_time = gathered.column("publish_time")
    fields = decode_fields(gathered)
    if log_time.size > 1 and np.any(np.diff(log_time) < 0):
        order = np.argsort(log_time, kind="stable")
        log_time, publish_time = log_time[order], publish_time[order]
        fields = {k: v[order] for k, v in fields.items()}
    return TopicData(
        name=name,
        type_name=type_name,
        log_time=log_time,
        publish_time=publish_time,
        fields=fields,
        offered_qos_profiles=parse_qos_profiles(channel.metadata.get("offered_qos_profiles")),
        type_hash=channel.metadata.get("topic_type_hash", ""),
        definition=channel.schema_text,
    )
