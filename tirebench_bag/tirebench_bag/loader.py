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
(:class:`MixedRunsError`).  A single file without an identity is read
(:mod:`.mcap_files`).

The run metadata and counts come from the CRC-checked MCAP records (the
latest of each), ``metadata.yaml``'s custom_data only when a bag has none:
that file carries no checksum.  An unreadable ``metadata.yaml`` is a warning,
and the ``.mcap`` files of the directory are read instead (:mod:`.storage`).
The run verdict likewise: ``metadata.yaml``'s, else the latest record
(:mod:`.verdict_record`).

Where the pieces are: locating the files, :mod:`.storage`; decoding into
arrays, :mod:`.decoding`; SQLite bags, :mod:`.sqlite_storage`; undecoded
messages (:func:`read_raw`), :mod:`.raw_messages`.

No rclpy here.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from .damage import Damage
from .decoding import TopicData, gather, topic_data
from .errors import BagError, DamagedBagWarning, MissingTopicError, TruncatedBagWarning
from .file_scan import FileScan
from .mcap_files import FileReport, read_mcap_files, records_named, recovery_message
from .message_definitions import normalize_type_name
from .metadata import BagInfo
from .raw_messages import RawBag, RawMessage, read_raw
from .run_metadata import (
    COUNTS_RECORD,
    RECOVERY_RECORD,
    RUN_RECORD,
    ReceptionCounts,
    RunMetadata,
    from_custom_data,
)
from .sqlite_storage import load_sqlite
from .storage import bag_storage
from .verdict_record import VERDICT_RECORD, Verdict

__all__ = ["Bag", "RawBag", "RawMessage", "load_bag", "read_raw", "run_and_counts"]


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
        verdict: the run verdict the bag carries (:mod:`.verdict_record`; None: it has none).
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
    verdict: Verdict | None = None  # None: the bag carries none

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
        gathered, reports = load_sqlite(directory, files, wanted)
    elif storage == "mcap":
        scans, reports, lost = read_mcap_files(
            directory, files, wanted, damaged, notes, Path(path).is_dir()
        )
        gathered = gather(scans)
    else:
        raise BagError(f"bag {directory}: storage {storage!r} is not supported (mcap, sqlite3 are)")
    available = {name: normalize_type_name(g.channel.schema_name) for name, g in gathered.items()}
    for name in require:
        if name not in gathered:
            raise MissingTopicError(name, list(available), str(directory))
    loaded = {
        name: topic_data(name, g)
        for name, g in gathered.items()
        if wanted is None or name in wanted
    }
    emptied = sorted(name for name, topic in loaded.items() if lost and len(topic) == 0)
    if emptied:
        notes.append(
            f"bag {directory}: no message of {', '.join(emptied)} is left in the intact chunks"
        )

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


def _verdict(info: BagInfo | None, scans: list[FileScan]) -> Verdict | None:
    """The run verdict: metadata.yaml custom_data (final), else the last ``tirebench_verdict``
    record; None when the bag has none, or (with a warning) when it does not decode."""
    try:
        if info is not None:
            verdict = Verdict.from_custom_data(info.custom_data)
            if verdict is not None:
                return verdict
        records = records_named(scans, VERDICT_RECORD)
        return Verdict.from_record(records[-1]) if records else None
    except ValueError as error:
        warnings.warn(f"the bag's run verdict cannot be read: {error}", stacklevel=3)
        return None


def run_and_counts(
    directory: Path, scans: list[FileScan], custom: dict[str, str], notes: list[str]
) -> tuple[RunMetadata | None, ReceptionCounts | None]:
    """The run metadata and counts: the latest MCAP record of each (CRC-checked), else custom_data.

    A record that does not parse is a warning, not an error (the messages are still good).
    """
    run_records = records_named(scans, RUN_RECORD)
    count_records = records_named(scans, COUNTS_RECORD)
    for recovery in records_named(scans, RECOVERY_RECORD)[-1:]:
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
