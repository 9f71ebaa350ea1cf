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

Every checksum is verified (:mod:`.reader`).  A bag with a damaged chunk or
record is refused (:class:`DamagedBagError`, one line naming the file, chunk,
log-time range and messages lost) unless ``damaged="skip"``: then only the
intact chunks are read, with a :class:`DamagedBagWarning`.  This module is
the one place every tool reads bags through (analysis, replay, recovery,
fit/calibrate/compare, ``tirebench info``).

One run per bag: the files of a directory must carry one run identity
(``run_id`` of their ``tirebench_run`` records); files of different runs, or a
file without an identity beside another file, are refused
(:class:`MixedRunsError`).  A single file without an identity is read.

The run metadata and counts come from the CRC-checked MCAP records (the
latest of each), ``metadata.yaml``'s custom_data only when a bag has none:
that file carries no checksum.  An unreadable ``metadata.yaml`` is a warning,
and the ``.mcap`` files of the directory are read instead.

No rclpy here.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, SupportsFloat, SupportsIndex

import numpy as np

from .cdr import UnsupportedLayout, decode_block, merge_pieces
from .errors import (
    BagError,
    DamagedBagError,
    DamagedBagWarning,
    MissingTopicError,
    MixedRunsError,
    TruncatedBagWarning,
)
from .message_definitions import message_typestore, normalize_type_name, parse_schema
from .metadata import METADATA_FILE, BagInfo
from .qos import QosProfileRecord, parse_qos_profiles
from .reader import ChannelInfo, Damage, FileScan, MessageTable, scan_mcap
from .run_metadata import (
    COUNTS_RECORD,
    RECOVERY_RECORD,
    RUN_RECORD,
    ReceptionCounts,
    RunMetadata,
    from_custom_data,
)

if TYPE_CHECKING:
    # Only the type: the verdict format belongs to the launcher, imported lazily in _verdict.
    from tirebench_bringup.verdict import Verdict

_INDEX_SUFFIX = re.compile(r"_(\d+)\.(mcap|db3)$")
DAMAGE_POLICIES = ("refuse", "skip")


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
    damage: list[Damage] = field(default_factory=list)
    data_crc: str = "absent"
    summary_crc: str = "absent"
    messages_expected: int | None = None
    run_id: str = ""
    messages_intact: int = 0  # messages of every topic in the intact chunks

    @classmethod
    def of(cls, scan: FileScan, run_id: str = "") -> FileReport:
        return cls(
            scan.path.name,
            scan.complete,
            scan.chunks,
            scan.message_count,
            scan.bytes_read,
            scan.size,
            scan.error,
            list(scan.damage),
            scan.data_crc,
            scan.summary_crc,
            scan.messages_expected,
            run_id,
            scan.messages_read,
        )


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
        damage: the damaged parts that lost data (read with ``damaged="skip"``; else the load
        refuses).
    """

    path: Path
    topics: dict[str, TopicData]
    available_topics: dict[str, str]
    info: BagInfo | None
    run: RunMetadata | None
    counts: ReceptionCounts | None
    files: list[FileReport]
    warnings: list[str] = field(default_factory=list)
    damage: list[Damage] = field(default_factory=list)
    verdict: Verdict | None = None  # None: none in the bag, or no tirebench_bringup (_verdict)

    @property
    def damaged(self) -> bool:
        return bool(self.damage)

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


def read_bag_info(directory: Path) -> tuple[BagInfo | None, str | None]:
    """``metadata.yaml`` of a bag directory: (info, None), or (None, why it cannot be used)."""
    import yaml

    try:
        return BagInfo.read(directory), None
    except (OSError, UnicodeDecodeError) as error:
        return None, f"its {METADATA_FILE} cannot be read ({type(error).__name__}: {error})"
    except yaml.YAMLError as error:
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        return None, f"its {METADATA_FILE} is not valid YAML ({first})"
    except (ValueError, KeyError, TypeError, AttributeError, IndexError) as error:
        detail = (
            f"missing key {error}"
            if isinstance(error, KeyError)
            else str(error) or type(error).__name__
        )
        return None, f"its {METADATA_FILE} is not a rosbag2 metadata document ({detail})"


def _listed_files(path: Path, info: BagInfo) -> list[Path] | str:
    files = []
    for name in info.relative_file_paths:
        if not isinstance(name, str) or not name or "\0" in name:
            return f"its {METADATA_FILE} lists a file name that is not a path: {name!r}"
        files.append(path / Path(name).name if not (path / name).exists() else path / name)
    return files


def bag_storage(
    path: str | Path, notes: list[str] | None = None
) -> tuple[Path, list[Path], BagInfo | None, str]:
    """(bag directory, storage files in order, metadata or None, storage id).

    ``notes`` collects warnings (an unusable ``metadata.yaml``: the directory's
    ``.mcap`` files are read instead).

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
        info, problem = read_bag_info(path)
        listed = _listed_files(path, info) if info is not None else []
        if isinstance(listed, str):
            info, problem = None, listed
        if info is not None and isinstance(listed, list):
            missing = [str(f) for f in listed if not f.exists()]
            if missing:
                raise BagError(
                    f"bag {path}: metadata.yaml lists files that are missing: {', '.join(missing)}"
                )
            storage = info.storage_identifier or "mcap"
            if storage not in ("mcap", "sqlite3"):
                raise BagError(
                    f"bag {path}: metadata.yaml names storage {storage!r} (mcap and sqlite3 are "
                    "read)"
                )
            return path, listed, info, storage
        if notes is not None:
            notes.append(
                f"bag {path}: {problem}; it is ignored and the directory's .mcap files are read"
            )
    mcaps = sorted(path.glob("*.mcap"), key=_index_key)
    if mcaps:
        return path, mcaps, None, "mcap"
    db3 = sorted(path.glob("*.db3"), key=_index_key)
    if db3:
        return path, db3, None, "sqlite3"
    raise BagError(f"{path} is not a bag: no {METADATA_FILE} and no .mcap files in it")


# -- decoding ---------------------------------------------------------------------
def _flatten(value: object, prefix: str, out: dict[str, object]) -> None:
    if hasattr(value, "__dataclass_fields__"):
        for name in value.__dataclass_fields__:
            _flatten(getattr(value, name), f"{prefix}{name}.", out)
    elif isinstance(value, np.ndarray) or isinstance(value, (list, tuple)):
        for index, item in enumerate(value):
            _flatten(item, f"{prefix[:-1]}[{index}].", out)
    else:
        out[prefix[:-1]] = value


def _real(value: object) -> float:
    """``float(value)`` for a decoded field, with float's own error for what is not a number."""
    if isinstance(value, SupportsFloat | SupportsIndex):
        return float(value)
    kind = type(value).__name__
    raise TypeError(f"float() argument must be a string or a real number, not {kind!r}")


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
                [np.nan if v is None or isinstance(v, str) else _real(v) for v in values]
            )
    return columns


@dataclass
class _Gathered:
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


def _decode_fields(gathered: _Gathered) -> dict[str, np.ndarray]:
    channel = gathered.channel
    type_name = normalize_type_name(channel.schema_name)
    count = len(gathered)
    if count == 0:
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


def _scan_of_messages(
    path: Path, channel: ChannelInfo, datas: list[bytes], times: list[int]
) -> FileScan:
    """A FileScan holding messages that come from elsewhere (a SQLite bag read by rosbags)."""
    joined = b"".join(datas)
    lengths = np.fromiter((len(d) for d in datas), dtype=np.int64, count=len(datas))
    offsets = (
        np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64) if len(datas) else lengths
    )
    scan = FileScan(path=path, complete=True, size=len(joined))
    scan.buffers = [np.frombuffer(joined, dtype=np.uint8)]
    scan.channels = {channel.id: channel}
    stamp = np.array(times, dtype=np.int64)
    scan.messages = MessageTable(
        np.full(len(datas), channel.id, dtype=np.uint16),
        np.zeros(len(datas), np.uint32),
        stamp,
        stamp.copy(),
        np.zeros(len(datas), np.int32),
        offsets,
        lengths,
    )
    return scan


def _load_sqlite(
    directory: Path, files: list[Path], topics: set[str] | None
) -> tuple[dict[str, _Gathered], list[FileReport]]:
    from rosbags.rosbag2 import Reader

    by_topic: dict[str, _Gathered] = {}
    with Reader(directory) as reader:
        received: dict[int, tuple[list[bytes], list[int]]] = {}
        channels: dict[int, ChannelInfo] = {}
        for connection in reader.connections:
            channels[connection.id] = ChannelInfo(
                id=connection.id,
                topic=connection.topic,
                message_encoding="cdr",
                metadata={"topic_type_hash": connection.digest or ""},
                schema_name=connection.msgtype,
                schema_encoding="ros2msg" if connection.msgdef.format.name == "MSG" else "ros2idl",
                schema_text=connection.msgdef.data,
            )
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
        reports = [
            FileReport(
                p.name, True, 0, count if index == 0 else 0, p.stat().st_size, p.stat().st_size
            )
            for index, p in enumerate(files)
        ]
    return by_topic, reports


def _verdict(info: BagInfo | None, scans: list[FileScan]) -> Verdict | None:
    """The run verdict: metadata.yaml custom_data (final), else the last ``tirebench_verdict``
    record.

    The verdict's record format and policy belong to the launcher
    (:mod:`tirebench_bringup.verdict`), so it is imported here, lazily: this
    library imports and reads bags without tirebench_bringup, and a bag read
    where tirebench_bringup is not installed has ``verdict`` None.
    """
    try:
        from tirebench_bringup.verdict import VERDICT_RECORD, Verdict
    except ImportError:
        return None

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
    return [
        record for scan in scans for record_name, record in scan.metadata if record_name == name
    ]


def recovery_message(path: Path, reports: list[FileReport], has_metadata: bool) -> str:
    """The warning for a bag that was not closed: what was recovered and how to repair it."""
    recovered = sum(r.messages for r in reports)
    broken = [r for r in reports if not r.complete]
    parts = []
    if not has_metadata:
        parts.append(
            "has no usable metadata.yaml (the recorder did not close it, or it is unreadable)"
        )
    for report in broken:
        parts.append(
            f"file {report.name} ends without a summary: read {report.chunks} complete chunks, "
            f"{report.bytes_read} of {report.size} bytes; the chunk being written when it stopped "
            "is lost"
        )
    return (
        f"bag {path} was cut short: it {'; '.join(parts)}. Recovered {recovered} messages. "
        f"Rewrite it as a complete bag with: tirebench recover {path}"
    )


def _file_run_id(scan: FileScan) -> str:
    runs = [record for name, record in scan.metadata if name == RUN_RECORD]
    return runs[-1].get("run_id", "") if runs else ""


def check_one_run(directory: Path, scans: list[FileScan]) -> list[str]:
    """Run identity of each file; one run per bag (module docstring).

    Raises:
        MixedRunsError: several files that do not all carry one and the same run identity.
    """
    ids = [_file_run_id(scan) for scan in scans]
    if len(scans) > 1:
        without = [scan.path.name for scan, run_id in zip(scans, ids, strict=True) if not run_id]
        if without:
            raise MixedRunsError(
                f"bag {directory}: {len(scans)} files, and {', '.join(without)} carries no run "
                "identity "
                "(no run_id in its tirebench_run record: another tool's or an older recording), so "
                "the files "
                "cannot be shown to be one run; read each file on its own (give its .mcap path)"
            )
        runs: dict[str, list[str]] = {}
        for scan, run_id in zip(scans, ids, strict=True):
            runs.setdefault(run_id, []).append(scan.path.name)
        if len(runs) > 1:
            listing = "; ".join(
                f"run {run_id}: {', '.join(names)}" for run_id, names in runs.items()
            )
            raise MixedRunsError(
                f"bag {directory} mixes files of {len(runs)} runs ({listing}); "
                "a bag holds one run: move each run's files into a directory of its own"
            )
    return ids


def damage_message(path: Path, damage: list[Damage], reports: list[FileReport]) -> str:
    """One line: what is damaged, what was lost, how to go on."""
    shown = "; ".join(d.describe() for d in damage[:3])
    more = f"; and {len(damage) - 3} more damaged part(s)" if len(damage) > 3 else ""
    read = sum(r.messages_intact for r in reports)
    expected = [r.messages_expected for r in reports]
    total = (
        f" {sum(r.messages_expected for r in reports if r.messages_expected is not None)} messages "
        "per "
        "the verified summaries,"
        if all(e is not None for e in expected)
        else ""
    )
    return (
        f"bag {path} is damaged (checksum or structure): {shown}{more}.{total} {read} messages are "
        "in the "
        "intact chunks"
    )


def read_mcap_files(
    directory: Path,
    files: list[Path],
    wanted: set[str] | None,
    damaged: str,
    notes: list[str],
    whole_directory: bool = True,
) -> tuple[list[FileScan], list[FileReport], list[Damage]]:
    """Scan the files, check one run per bag and apply the damage policy.

    ``whole_directory``: a bag directory was given (not one file of it): every ``.mcap`` file in it
    counts for the one-run check, listed in metadata.yaml or not.

    Returns (scans, reports, the damage that lost data).

    Raises:
        DamagedBagError: damage and ``damaged == "refuse"``.
        MixedRunsError: files of several runs.
    """
    if damaged not in DAMAGE_POLICIES:
        raise BagError(f"damaged must be one of {', '.join(DAMAGE_POLICIES)}, got {damaged!r}")
    scans = [scan_mcap(f, wanted) for f in files]
    # .mcap files in the directory that metadata.yaml does not list: one run per directory still
    # holds.
    listed = {f.resolve() for f in files}
    extras = (
        [f for f in sorted(directory.glob("*.mcap"), key=_index_key) if f.resolve() not in listed]
        if whole_directory
        else []
    )
    check_one_run(directory, scans + [scan_mcap(f, ()) for f in extras])
    ids = [_file_run_id(scan) for scan in scans]
    if all(scan.size == 0 for scan in scans):
        raise BagError(
            f"bag {directory} holds no data: "
            f"{', '.join(f'{s.path.name} is empty (0 bytes)' for s in scans)}"
        )
    reports = [FileReport.of(scan, run_id) for scan, run_id in zip(scans, ids, strict=True)]
    lost = [d for scan in scans for d in scan.content_damage]
    benign = [d for scan in scans for d in scan.damage if not d.content]
    for damage in benign:
        notes.append(f"bag {directory}: {damage.describe()}; the data read is intact")
    if lost:
        message = damage_message(directory, lost, reports)
        if damaged == "refuse":
            raise DamagedBagError(
                f"{message}; nothing of it is used. tirebench analyze and replay read the intact "
                "chunks with "
                f'--skip-damaged (load_bag: damaged="skip"); tirebench recover {directory} keeps '
                "them in a new "
                "bag",
                lost,
            )
        notes.append(f"{message}: only they are read, every number comes from them")
    return scans, reports, lost


def load_bag(
    path: str | Path,
    topics: Iterable[str] | None = None,
    require: Iterable[str] = (),
    *,
    damaged: str = "refuse",
) -> Bag:
    """Load a bag (see module docstring).

    Args:
        path: bag directory or ``.mcap`` file.
        topics: load only these topics (None: all).
        require: topics that must be present.
        damaged: ``refuse`` (default) a bag with a damaged chunk or record, or ``skip`` the damaged
            parts and read the intact chunks (the bag's ``damage`` and ``warnings`` say what is
            missing).

    Raises:
        BagError: no bag at ``path``, or unreadable.
        DamagedBagError: damaged, and ``damaged="refuse"``.
        MixedRunsError: files of different runs in one directory.
        MissingTopicError: a required topic is not in the bag.
    """
    notes: list[str] = []
    directory, files, info, storage = bag_storage(path, notes)
    wanted = None if topics is None else set(topics) | set(require)
    scans: list[FileScan] = []
    lost: list[Damage] = []
    if storage == "sqlite3":
        gathered, reports = _load_sqlite(directory, files, wanted)
    elif storage == "mcap":
        scans, reports, lost = read_mcap_files(
            directory, files, wanted, damaged, notes, Path(path).is_dir()
        )
        gathered = _gather(scans)
    else:
        raise BagError(f"bag {directory}: storage {storage!r} is not supported (mcap, sqlite3 are)")
    available = {name: normalize_type_name(g.channel.schema_name) for name, g in gathered.items()}
    for name in require:
        if name not in gathered:
            raise MissingTopicError(name, list(available), str(directory))
    loaded = {
        name: _topic_data(name, g)
        for name, g in gathered.items()
        if wanted is None or name in wanted
    }

    custom = from_custom_data(info.custom_data) if info is not None else {}
    if "write_error" in custom:
        notes.append(f"the recorder could not write the whole bag: {custom['write_error']}")
    run, counts = run_and_counts(directory, scans, custom, notes)

    bag = Bag(
        path=Path(path),
        topics=loaded,
        available_topics=available,
        info=info,
        run=run,
        counts=counts,
        files=reports,
        damage=lost,
        verdict=_verdict(info, scans),
    )
    if not bag.complete and storage == "mcap":
        message = recovery_message(Path(path), reports, info is not None)
        bag.warnings.append(message)
        warnings.warn(message, TruncatedBagWarning, stacklevel=2)
    for note in notes:
        bag.warnings.append(note)
        warnings.warn(
            note,
            DamagedBagWarning if (lost or "damaged" in note or "CRC" in note) else UserWarning,
            stacklevel=2,
        )
    return bag


def run_and_counts(
    directory: Path, scans: list[FileScan], custom: dict[str, str], notes: list[str]
) -> tuple[RunMetadata | None, ReceptionCounts | None]:
    """The run metadata and counts: the latest MCAP record of each (CRC-checked), else custom_data.

    A record that does not parse is a warning, not an error (the messages are still good).
    """
    run_records = _records(scans, RUN_RECORD)
    count_records = _records(scans, COUNTS_RECORD)
    for recovery in _records(scans, RECOVERY_RECORD)[-1:]:
        notes.append(
            f"bag {directory} was recovered from the damaged bag "
            f"{recovery.get('recovered_from', '?')}, "
            f"which lost {recovery.get('messages_lost', 'unknown')} messages: "
            f"{recovery.get('damage', '?')}"
        )
    run: RunMetadata | None = None
    counts: ReceptionCounts | None = None
    for source, record in (
        (f"its {RUN_RECORD} record", run_records[-1] if run_records else None),
        ("its metadata.yaml custom_data", custom if "parameter_set" in custom else None),
    ):
        if record is None or run is not None:
            continue
        try:
            run = RunMetadata.from_record(record)
        except (ValueError, TypeError, AttributeError) as error:
            notes.append(
                f"bag {directory}: the run metadata of {source} does not parse ({error}); not used"
            )
    for source, record in (
        (f"its {COUNTS_RECORD} record", count_records[-1] if count_records else None),
        ("its metadata.yaml custom_data", custom if "counts" in custom else None),
    ):
        if record is None or counts is not None:
            continue
        try:
            counts = ReceptionCounts.from_record(record)
        except (ValueError, TypeError, KeyError, AttributeError) as error:
            notes.append(
                f"bag {directory}: the reception counts of {source} do not parse ({error}); not "
                "used"
            )
    return run, counts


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
    warnings: list[str] = field(default_factory=list)
    damage: list[Damage] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        """Closed cleanly: metadata.yaml present, every file intact and undamaged."""
        return self.info is not None and all(f.complete for f in self.files) and not self.damage

    def __iter__(self) -> Iterator[RawMessage]:
        return iter(self.messages)


def read_raw(
    path: str | Path, topics: Iterable[str] | None = None, *, damaged: str = "refuse"
) -> RawBag:
    """Every message (or those of ``topics``) undecoded, in log-time order; MCAP bags only.

    Checksums, damage policy and one run per bag as :func:`load_bag`; ``warnings`` and ``damage``
    of the result say what was skipped.
    """
    notes: list[str] = []
    directory, files, info, storage = bag_storage(path, notes)
    if storage != "mcap":
        raise BagError(f"bag {directory}: raw reading needs MCAP storage, this bag is {storage!r}")
    wanted = None if topics is None else set(topics)
    scans, reports, lost = read_mcap_files(
        directory, files, wanted, damaged, notes, Path(path).is_dir()
    )
    channels: dict[str, ChannelInfo] = {}
    messages: list[RawMessage] = []
    for scan in scans:
        for channel in scan.channels.values():
            channels.setdefault(channel.topic, channel)
        table = scan.messages
        topic_of = {cid: c.topic for cid, c in scan.channels.items()}
        for index, (cid, log, pub, seq) in enumerate(
            zip(
                table.channel.tolist(),
                table.log_time.tolist(),
                table.publish_time.tolist(),
                table.sequence.tolist(),
                strict=True,
            )
        ):
            messages.append(RawMessage(topic_of[cid], log, pub, seq, scan.payload(index)))
    if any(b.log_time < a.log_time for a, b in zip(messages, messages[1:], strict=False)):
        messages.sort(key=lambda m: m.log_time)
    if not all(r.complete for r in reports) or info is None:
        notes.append(recovery_message(directory, reports, info is not None))
    return RawBag(
        directory,
        info,
        channels,
        messages,
        [r for s in scans for r in s.metadata],
        reports,
        notes,
        lost,
    )
