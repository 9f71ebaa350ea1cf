"""Load a bag into numpy arrays, one array per message field, per topic.

``load_bag(path)`` accepts a rosbag2 bag directory (MCAP, or SQLite through
``rosbags``) or a single ``.mcap`` file, written by the tirebench recorder,
by rosbag2 or by ``rosbags``.  Every topic's messages come out as
:class:`TopicData`: ``log_time`` and ``publish_time`` [ns] and a dict of
field arrays keyed by path (``step``, ``header.stamp.sec``, ``tire_speed``,
...), decoded in bulk (:mod:`.cdr`) with a per-message fallback through
``rosbags`` for messages that are not of fixed layout.

A bag cut short (recorder killed: no ``metadata.yaml``, last file without
summary) is read up to its last complete chunk; the load then warns
(:class:`TruncatedBagWarning`) with how much was recovered and the command
that rewrites the bag as a complete one (``tirebench recover``).

No rclpy here.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .cdr import UnsupportedLayout, decode_block, merge_pieces
from .errors import BagError, MissingTopicError, TruncatedBagWarning
from .message_definitions import normalize_type_name, parse_schema
from .metadata import METADATA_FILE, BagInfo
from .qos import parse_qos_profiles
from .reader import ChannelInfo, FileScan, MessageTable, scan_mcap
from .run_metadata import COUNTS_RECORD, RUN_RECORD, ReceptionCounts, RunMetadata, from_custom_data

_INDEX_SUFFIX = re.compile(r"_(\d+)\.(mcap|db3)$")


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
    offered_qos_profiles: list[dict[str, Any]] = field(default_factory=list)
    type_hash: str = ""
    definition: str = ""

    def __len__(self) -> int:
        return len(self.log_time)

    def __getitem__(self, path: str) -> np.ndarray:
        try:
            return self.fields[path]
        except KeyError:
            raise KeyError(f"topic {self.name} ({self.type_name}) has no field {path!r}; "
                           f"it has: {', '.join(self.fields)}") from None

    def __contains__(self, path: str) -> bool:
        return path in self.fields

    @property
    def stamp(self) -> np.ndarray:
        """``header.stamp`` (or a Clock's ``clock``) in seconds, float64."""
        for prefix in ("header.stamp", "clock"):
            if f"{prefix}.sec" in self.fields:
                return self.fields[f"{prefix}.sec"].astype(np.float64) + self.fields[f"{prefix}.nanosec"] * 1e-9
        raise KeyError(f"topic {self.name} ({self.type_name}) has no header stamp")


@dataclass
class FileReport:
    """How one storage file was read."""

    name: str
    complete: bool
    chunks: int
    messages: int
    bytes_read: int
    size: int
    error: str | None = None


@dataclass
class Bag:
    """A loaded bag.

    Attributes:
        path: the bag directory (or file).
        topics: loaded topics by name.
        available_topics: every topic in the bag → type (loaded or not).
        info: ``metadata.yaml`` (None when the bag was not closed).
        run: the run metadata (from custom_data or the ``tirebench_run`` record).
        counts: the recorder's reception counts (None when it did not finish).
        files: how each file was read.
        warnings: what the load warned about.
    """

    path: Path
    topics: dict[str, TopicData]
    available_topics: dict[str, str]
    info: BagInfo | None
    run: RunMetadata | None
    counts: ReceptionCounts | None
    files: list[FileReport]
    warnings: list[str] = field(default_factory=list)
    verdict: Any = None  # tirebench_bringup.verdict.Verdict, None when the bag has none

    @property
    def complete(self) -> bool:
        """Closed cleanly: metadata.yaml present and every file intact."""
        return self.info is not None and all(f.complete for f in self.files)

    @property
    def message_count(self) -> int:
        return sum(len(t) for t in self.topics.values())

    def topic(self, name: str) -> TopicData:
        """A loaded topic by name.

        Raises:
            MissingTopicError: the bag has no such topic (the message lists what it has).
        """
        if name in self.topics:
            return self.topics[name]
        raise MissingTopicError(name, list(self.available_topics), str(self.path))

    def topics_of_type(self, type_name: str) -> list[str]:
        wanted = normalize_type_name(type_name)
        return sorted(name for name, t in self.available_topics.items() if t == wanted)


# -- locating the files ---------------------------------------------------------
def _index_key(path: Path) -> tuple[int, str]:
    match = _INDEX_SUFFIX.search(path.name)
    return (int(match.group(1)) if match else -1, path.name)


def bag_storage(path: str | Path) -> tuple[Path, list[Path], BagInfo | None, str]:
    """(bag directory, storage files in order, metadata or None, storage id).

    Raises:
        BagError: nothing that looks like a bag at ``path``.
    """
    path = Path(path)
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagError(f"{path} is not an .mcap file or a bag directory")
        return path.parent, [path], None, "mcap"
    if not path.is_dir():
        raise BagError(f"no bag at {path} (no such file or directory)")
    info: BagInfo | None = None
    if (path / METADATA_FILE).is_file():
        info = BagInfo.read(path)
        files = [path / Path(p).name if not (path / p).exists() else path / p for p in info.relative_file_paths]
        missing = [str(f) for f in files if not f.exists()]
        if missing:
            raise BagError(f"bag {path}: metadata.yaml lists files that are missing: {', '.join(missing)}")
        return path, files, info, info.storage_identifier or "mcap"
    mcaps = sorted(path.glob("*.mcap"), key=_index_key)
    if mcaps:
        return path, mcaps, None, "mcap"
    db3 = sorted(path.glob("*.db3"), key=_index_key)
    if db3:
        return path, db3, None, "sqlite3"
    raise BagError(f"{path} is not a bag: no {METADATA_FILE} and no .mcap files in it")


# -- decoding ---------------------------------------------------------------------
def _flatten(value: Any, prefix: str, out: dict[str, Any]) -> None:
    if hasattr(value, "__dataclass_fields__"):
        for name in value.__dataclass_fields__:
            _flatten(getattr(value, name), f"{prefix}{name}.", out)
    elif isinstance(value, np.ndarray) or isinstance(value, (list, tuple)):
        for index, item in enumerate(value):
            _flatten(item, f"{prefix[:-1]}[{index}].", out)
    else:
        out[prefix[:-1]] = value


def _decode_generic(type_name: str, definition: str, messages: list[memoryview]) -> dict[str, np.ndarray]:
    """Per-message decoding through ``rosbags`` (messages that are not of fixed layout)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(definition, type_name))
    rows: list[dict[str, Any]] = []
    for data in messages:
        row: dict[str, Any] = {}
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
            columns[name] = np.array([np.nan if v is None or isinstance(v, str) else float(v) for v in values])
    return columns


@dataclass
class _Gathered:
    """One topic's messages across files: (scan, its rows of this topic) per file."""

    channel: ChannelInfo
    pieces: list[tuple[FileScan, MessageTable]] = field(default_factory=list)

    def __len__(self) -> int:
        return sum(len(table) for _, table in self.pieces)

    def column(self, name: str) -> np.ndarray:
        return np.concatenate([getattr(t, name) for _, t in self.pieces]) if self.pieces else np.zeros(0, np.int64)

    def payloads(self) -> list[memoryview]:
        out = []
        for scan, table in self.pieces:
            for buffer, offset, length in zip(table.buffer.tolist(), table.offset.tolist(), table.length.tolist()):
                out.append(memoryview(scan.buffers[buffer])[offset:offset + length])
        return out

    def blocks(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(message indices, (n, length) uint8 rows) per byte length, gathered from the chunk buffers."""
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
                out.append((base + np.concatenate([r for r, _ in parts]), np.concatenate([b for _, b in parts])))
            base += len(table)
        return out


def _decode_fields(gathered: _Gathered) -> dict[str, np.ndarray]:
    channel = gathered.channel
    type_name = normalize_type_name(channel.schema_name)
    count = len(gathered)
    if count == 0:
        return {}
    if channel.schema_encoding != "ros2msg":
        raise BagError(f"type {type_name}: schema encoding {channel.schema_encoding!r} is not supported "
                       "(ros2msg is)")
    try:
        definitions = parse_schema(type_name, channel.schema_text)
        pieces = []
        for indices, block in gathered.blocks():
            pieces += [(indices[rows], values) for rows, values in decode_block(definitions, type_name, block)]
        return merge_pieces(count, pieces)
    except (UnsupportedLayout, ValueError):
        return _decode_generic(type_name, channel.schema_text, gathered.payloads())


def _gather(scans: list[FileScan]) -> dict[str, _Gathered]:
    by_topic: dict[str, _Gathered] = {}
    for scan in scans:
        ids_of: dict[str, list[int]] = {}
        for channel_id, channel in scan.channels.items():
            by_topic.setdefault(channel.topic, _Gathered(channel))
            ids_of.setdefault(channel.topic, []).append(channel_id)
        for topic, ids in ids_of.items():
            mask = np.isin(scan.messages.channel, ids)
            if mask.any():
                by_topic[topic].pieces.append((scan, scan.messages.select(mask)))
    return by_topic


def _topic_data(name: str, gathered: _Gathered) -> TopicData:
    channel = gathered.channel
    type_name = normalize_type_name(channel.schema_name)
    log_time = gathered.column("log_time")
    publish_time = gathered.column("publish_time")
    fields = _decode_fields(gathered)
    if log_time.size > 1 and np.any(np.diff(log_time) < 0):
        order = np.argsort(log_time, kind="stable")
        log_time, publish_time = log_time[order], publish_time[order]
        fields = {k: v[order] for k, v in fields.items()}
    return TopicData(name=name, type_name=type_name, log_time=log_time, publish_time=publish_time, fields=fields,
                     offered_qos_profiles=parse_qos_profiles(channel.metadata.get("offered_qos_profiles")),
                     type_hash=channel.metadata.get("topic_type_hash", ""), definition=channel.schema_text)


def _scan_of_messages(path: Path, channel: ChannelInfo, datas: list[bytes], times: list[int]) -> FileScan:
    """A FileScan holding messages that come from elsewhere (a SQLite bag read by rosbags)."""
    joined = b"".join(datas)
    lengths = np.fromiter((len(d) for d in datas), dtype=np.int64, count=len(datas))
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64) if len(datas) else lengths
    scan = FileScan(path=path, complete=True, size=len(joined))
    scan.buffers = [np.frombuffer(joined, dtype=np.uint8)]
    scan.channels = {channel.id: channel}
    stamp = np.array(times, dtype=np.int64)
    scan.messages = MessageTable(np.full(len(datas), channel.id, dtype=np.uint16), np.zeros(len(datas), np.uint32),
                                 stamp, stamp.copy(), np.zeros(len(datas), np.int32), offsets, lengths)
    return scan


def _load_sqlite(directory: Path, files: list[Path],
                 topics: set[str] | None) -> tuple[dict[str, _Gathered], list[FileReport]]:
    from rosbags.rosbag2 import Reader

    by_topic: dict[str, _Gathered] = {}
    with Reader(directory) as reader:
        received: dict[int, tuple[list[bytes], list[int]]] = {}
        channels: dict[int, ChannelInfo] = {}
        for connection in reader.connections:
            channels[connection.id] = ChannelInfo(
                id=connection.id, topic=connection.topic, message_encoding="cdr",
                metadata={"topic_type_hash": connection.digest or ""}, schema_name=connection.msgtype,
                schema_encoding="ros2msg" if connection.msgdef.format.name == "MSG" else "ros2idl",
                schema_text=connection.msgdef.data)
            by_topic.setdefault(connection.topic, _Gathered(channels[connection.id]))
            received[connection.id] = ([], [])
        wanted = [c for c in reader.connections if topics is None or c.topic in topics]
        for connection, timestamp, data in reader.messages(connections=wanted):
            received[connection.id][0].append(bytes(data))
            received[connection.id][1].append(timestamp)
        for connection_id, (datas, times) in received.items():
            if datas:
                channel = channels[connection_id]
                scan = _scan_of_messages(directory, channel, datas, times)
                by_topic[channel.topic].pieces.append((scan, scan.messages))
        count = sum(len(g) for g in by_topic.values())
        reports = [FileReport(p.name, True, 0, count if index == 0 else 0, p.stat().st_size, p.stat().st_size)
                   for index, p in enumerate(files)]
    return by_topic, reports


def _verdict(info: BagInfo | None, scans: list[FileScan]) -> Any:
    """The run verdict: metadata.yaml custom_data (final), else the last ``tirebench_verdict`` record."""
    from tirebench_bringup.verdict import VERDICT_RECORD, Verdict

    try:
        if info is not None:
            verdict = Verdict.from_custom_data(info.custom_data)
            if verdict is not None:
                return verdict
        records = _records(scans, VERDICT_RECORD)
        return Verdict.from_record(records[-1]) if records else None
    except ValueError as error:
        warnings.warn(f"the bag's run verdict cannot be read: {error}", stacklevel=3)
        return None


def _records(scans: list[FileScan], name: str) -> list[dict[str, str]]:
    return [record for scan in scans for record_name, record in scan.metadata if record_name == name]


def recovery_message(path: Path, reports: list[FileReport], has_metadata: bool) -> str:
    """The warning for a bag that was not closed: what was recovered and how to repair it."""
    recovered = sum(r.messages for r in reports)
    broken = [r for r in reports if not r.complete]
    parts = []
    if not has_metadata:
        parts.append("has no metadata.yaml (the recorder did not close it)")
    for report in broken:
        parts.append(f"file {report.name} ends without a summary: read {report.chunks} complete chunks, "
                     f"{report.bytes_read} of {report.size} bytes; the chunk being written when it stopped is lost")
    return (f"bag {path} was cut short: it {'; '.join(parts)}. Recovered {recovered} messages. "
            f"Rewrite it as a complete bag with: tirebench recover {path}")


def load_bag(path: str | Path, topics: Iterable[str] | None = None, require: Iterable[str] = ()) -> Bag:
    """Load a bag (see module docstring).

    Args:
        path: bag directory or ``.mcap`` file.
        topics: load only these topics (None: all).
        require: topics that must be present.

    Raises:
        BagError: no bag at ``path``, or unreadable.
        MissingTopicError: a required topic is not in the bag.
    """
    directory, files, info, storage = bag_storage(path)
    wanted = None if topics is None else set(topics) | set(require)
    scans: list[FileScan] = []
    if storage == "sqlite3":
        gathered, reports = _load_sqlite(directory, files, wanted)
    elif storage == "mcap":
        scans = [scan_mcap(f, wanted) for f in files]
        gathered = _gather(scans)
        reports = [FileReport(s.path.name, s.complete, s.chunks, s.message_count, s.bytes_read, s.size, s.error)
                   for s in scans]
    else:
        raise BagError(f"bag {directory}: storage {storage!r} is not supported (mcap, sqlite3 are)")
    available = {name: normalize_type_name(g.channel.schema_name) for name, g in gathered.items()}
    for name in require:
        if name not in gathered:
            raise MissingTopicError(name, list(available), str(directory))
    loaded = {name: _topic_data(name, g) for name, g in gathered.items() if wanted is None or name in wanted}

    custom = from_custom_data(info.custom_data) if info is not None else {}
    run_records = _records(scans, RUN_RECORD)
    run = RunMetadata.from_record(custom) if "parameter_set" in custom else (
        RunMetadata.from_record(run_records[-1]) if run_records else None)
    count_records = _records(scans, COUNTS_RECORD)
    counts = ReceptionCounts.from_record(custom) if "counts" in custom else (
        ReceptionCounts.from_record(count_records[-1]) if count_records else None)

    bag = Bag(path=Path(path), topics=loaded, available_topics=available, info=info, run=run, counts=counts,
              files=reports, verdict=_verdict(info, scans))
    if not bag.complete and storage == "mcap":
        message = recovery_message(Path(path), reports, info is not None)
        bag.warnings.append(message)
        warnings.warn(message, TruncatedBagWarning, stacklevel=2)
    return bag


@dataclass
class RawMessage:
    """One stored message, undecoded."""

    topic: str
    log_time: int
    publish_time: int
    sequence: int
    data: memoryview


@dataclass
class RawBag:
    """Undecoded messages of a bag in log-time order (replay, recovery)."""

    directory: Path
    info: BagInfo | None
    channels: dict[str, ChannelInfo]
    messages: list[RawMessage]
    metadata_records: list[tuple[str, dict[str, str]]]
    files: list[FileReport]

    def __iter__(self) -> Iterator[RawMessage]:
        return iter(self.messages)


def read_raw(path: str | Path, topics: Iterable[str] | None = None) -> RawBag:
    """Every message (or those of ``topics``) undecoded, in log-time order; MCAP bags only."""
    directory, files, info, storage = bag_storage(path)
    if storage != "mcap":
        raise BagError(f"bag {directory}: raw reading needs MCAP storage, this bag is {storage!r}")
    wanted = None if topics is None else set(topics)
    scans = [scan_mcap(f, wanted) for f in files]
    channels: dict[str, ChannelInfo] = {}
    messages: list[RawMessage] = []
    for scan in scans:
        for channel in scan.channels.values():
            channels.setdefault(channel.topic, channel)
        table = scan.messages
        topic_of = {cid: c.topic for cid, c in scan.channels.items()}
        for index, (cid, log, pub, seq) in enumerate(zip(table.channel.tolist(), table.log_time.tolist(),
                                                         table.publish_time.tolist(), table.sequence.tolist())):
            messages.append(RawMessage(topic_of[cid], log, pub, seq, scan.payload(index)))
    if any(b.log_time < a.log_time for a, b in zip(messages, messages[1:])):
        messages.sort(key=lambda m: m.log_time)
    reports = [FileReport(s.path.name, s.complete, s.chunks, s.message_count, s.bytes_read, s.size, s.error)
               for s in scans]
    return RawBag(directory, info, channels, messages, [r for s in scans for r in s.metadata], reports)
