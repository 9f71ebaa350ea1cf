"""Rewrite a bag that was cut short, or damaged, as a complete, conformant bag.

A recorder killed with SIGKILL (or a power cut) leaves MCAP files without
summary and a directory without ``metadata.yaml``; a disk or a copy may
damage bytes anywhere.  :func:`recover_bag` reads every *intact* chunk —
past a damaged one to every later intact one, each verified by its CRC
(:mod:`.reader`) — and writes the messages (same bytes, log and publish
times, sequence numbers, schemas, channel metadata) into a new bag with
summary, indexes, the ``rosbag2`` record and ``metadata.yaml``.  Every
tirebench metadata record is kept, in order (so the latest ``tirebench_run``,
the one with the controller's gains, is the one a reader takes).  The
reception counts the recorder could not write are recomputed from the
recovered messages' step numbers and marked as such.  What was lost goes
into a ``tirebench_recovery`` record (and ``tirebench.recovery_*``
custom_data), which every later load reports as a warning.

The new bag is written aside and checked before anything is reported or
replaced (:mod:`.recovery_check`): read back through the reader every tool
uses, every checksum verified, it must hold exactly the messages, topics and
metadata records written.  Then it is moved into place whole
(:mod:`.staging`): a killed recovery leaves neither a half-written bag nor a
scratch directory.  In place (``in_place=True``) the new bag must also hold
every message of the input's intact chunks (counted again from the files);
the original directory, as it was, is always kept beside the result, at
``<bag>.original`` (or ``<bag>.original-2``, …: :attr:`RecoveryResult.kept_original`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

from .damage import Damage
from .errors import BagError
from .mcap_files import FileReport
from .qos import parse_qos_profiles
from .raw_messages import read_raw
from .reader import scan_mcap
from .recovery_check import Written, check_written
from .run_metadata import (
    COUNTS_RECORD,
    RECOVERY_RECORD,
    RUN_RECORD,
    ReceptionCounts,
    step_reader,
    to_custom_data,
)
from .staging import Staging, free_name
from .writer import BagWriter


@dataclass
class RecoveryResult:
    """What :func:`recover_bag` did."""

    source: Path
    output: Path
    messages: int
    source_files: list[FileReport]
    damage: list[Damage] = field(default_factory=list)
    kept_original: Path | None = None
    warnings: list[str] = field(default_factory=list)

    @property
    def was_complete(self) -> bool:
        return all(f.complete for f in self.source_files)

    @property
    def verified(self) -> bool:
        """The source was complete, undamaged, and every file's data-section CRC verified."""
        return (
            self.was_complete
            and not self.damage
            and not any(f.damage for f in self.source_files)
            and all(f.data_crc == "verified" for f in self.source_files)
        )

    def describe(self) -> str:
        lines = [f"recovered {self.messages} messages from {self.source} into {self.output}"]
        for report in self.source_files:
            state = (
                "complete"
                if report.complete
                else (
                    f"cut short after {report.chunks} complete chunks ({report.bytes_read} of "
                    f"{report.size} bytes)"
                )
            )
            if report.damage:
                state += f"; {len(report.damage)} damaged part(s)"
            lines.append(f"  {report.name}: {report.messages} messages, {state}")
        for damage in self.damage:
            lines.append(f"  lost: {damage.describe()}")
        lines.append(f"  read back: {self.messages} messages, every checksum verified, as written")
        if self.kept_original is not None:
            lines.append(f"  the original bag, as it was, is kept in {self.kept_original}")
        if self.verified:
            lines.append(
                "(the bag was already complete and every checksum verified; the copy is identical "
                "in "
                "content)"
            )
        elif self.was_complete and not self.damage:
            lines.append(
                "(the bag was already complete; its chunks verify, but not every part of it could "
                "be "
                "verified: "
                + ", ".join(
                    sorted({f"{f.name} data-section CRC {f.data_crc}" for f in self.source_files})
                )
                + ")"
            )
        return "\n".join(lines)


def _write_recovered(
    source: Path, output: Path, compression: str
) -> tuple[RecoveryResult, Written]:
    """Write what ``source`` holds intact into a new bag at ``output``; what was written."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # kept in raw.warnings
        raw = read_raw(source, damaged="skip")
    if not raw.messages and not raw.channels:
        sizes = ", ".join(
            f"{r.name} ({r.size} bytes{': ' + r.error if r.error else ''})" for r in raw.files
        )
        raise BagError(
            f"nothing to recover from {source}: no intact chunk and no channel in {sizes}"
        )
    custom = dict(raw.info.custom_data) if raw.info is not None else {}
    records = _kept_records(raw.metadata_records)
    runs = [r for name, r in records if name == RUN_RECORD]
    if runs:
        custom.update(
            to_custom_data(runs[-1])
        )  # the CRC-checked record, not the unchecked metadata.yaml
    written = Written()
    writer = BagWriter(output, compression=compression, custom_data=custom)
    try:
        ids: dict[str, int] = {}
        steps = {}
        for topic, channel in raw.channels.items():
            ids[topic] = writer.add_topic(
                topic,
                channel.schema_name,
                offered_qos_profiles=parse_qos_profiles(
                    channel.metadata.get("offered_qos_profiles")
                ),
                type_hash=channel.metadata.get("topic_type_hash", ""),
                definition=channel.schema_text,
                serialization_format=channel.message_encoding,
            )
            written.topics[topic] = channel.schema_name
            steps[topic] = step_reader(channel.schema_name, channel.schema_text)

        def add_record(name: str, record: dict[str, str]) -> None:
            writer.add_file_metadata(name, record)
            written.record(name, record)

        for name, record in records:
            if name != RECOVERY_RECORD:
                add_record(name, record)
        had_counts = (
            any(name == COUNTS_RECORD for name, _ in records) or "tirebench.counts" in custom
        )
        counts = ReceptionCounts()
        for message in raw.messages:
            writer.write(
                ids[message.topic],
                message.data,
                message.log_time,
                message.publish_time,
                message.sequence,
            )
            written.message(
                message.topic,
                message.log_time,
                message.publish_time,
                message.sequence,
                message.data,
            )
            read_step = steps[message.topic]
            counts.topic(message.topic).add(read_step(message.data) if read_step else None)
        if not had_counts:
            for key, value in to_custom_data(counts.to_record()).items():
                writer.set_custom_data(key, value)
            writer.set_custom_data(
                "tirebench.counts_source",
                "recomputed by tirebench recover from the recovered messages "
                "(the recorder did not finish)",
            )
            add_record(COUNTS_RECORD, counts.to_record())
        writer.set_custom_data("tirebench.recovered_from", str(source))
        if raw.damage:
            summary = _recovery_record(source, raw.damage)
            add_record(RECOVERY_RECORD, summary)
            writer.set_custom_data("tirebench.recovery_damage", summary["damage"])
            writer.set_custom_data("tirebench.recovery_messages_lost", summary["messages_lost"])
    finally:
        writer.close()
    if writer.failure is not None:
        raise BagError(f"the recovered bag could not be written: {writer.failure}")
    result = RecoveryResult(
        source, output, len(raw.messages), raw.files, list(raw.damage), warnings=list(raw.warnings)
    )
    return result, written


def _kept_records(found: list[tuple[str, dict[str, str]]]) -> list[tuple[str, dict[str, str]]]:
    """The metadata records to copy, in order: each once (each file repeats the records of the
    files before it), ``rosbag2``'s left out (the new bag's writer writes its own)."""
    records: list[tuple[str, dict[str, str]]] = []
    for name, record in found:
        if name != "rosbag2" and (name, record) not in records:
            records.append((name, record))
    return records


def _recovery_record(source: Path, damage: list[Damage]) -> dict[str, str]:
    """The ``tirebench_recovery`` record: where from, what was damaged, how many messages lost."""
    lost = [d.messages_lost for d in damage]
    return {
        "recovered_from": str(source),
        "damage": "; ".join(d.describe() for d in damage),
        "messages_lost": (
            str(sum(n for n in lost if n is not None))
            if all(n is not None for n in lost)
            else "unknown"
        ),
    }


def _intact_messages(source: Path, reports: list[FileReport]) -> int:
    """Messages (all topics) in the input's intact chunks, counted again from the files
    themselves."""
    directory = source if source.is_dir() else source.parent
    total = 0
    for report in reports:
        total += scan_mcap(directory / report.name, ()).messages_read
    return total


def recover_bag(
    source: str | Path,
    output: str | Path | None = None,
    *,
    in_place: bool = False,
    compression: str = "lz4",
) -> RecoveryResult:
    """Rewrite ``source`` as a complete bag (module docstring).

    Args:
        source: the bag directory (or one ``.mcap`` file).
        output: the new bag directory; default ``<source>_recovered``.
        in_place: put the new bag at ``source``, the original directory moved beside it.
        compression: chunk compression of the new bag.

    Raises:
        BagError: ``output`` exists, both ``output`` and ``in_place`` given, nothing recoverable,
            the new bag does not read back as written, or (in place) it would hold fewer
            messages than the input's intact chunks.  Nothing is replaced or left behind then.
    """
    source = Path(source)
    if in_place and output is not None:
        raise BagError("give either an output directory or in_place, not both")
    keep: Path | None = None
    if in_place:
        if not source.is_dir():
            raise BagError(f"in-place recovery needs a bag directory, {source} is not one")
        target, keep = source, free_name(source, ".original")
    else:
        target = (
            Path(output) if output is not None else source.with_name(source.name + "_recovered")
        )
        if target.exists() and (not target.is_dir() or any(target.iterdir())):
            raise BagError(
                f"bag directory {target} already exists and is not empty; choose a new output"
            )
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise BagError(f"cannot write {target}: {error.strerror or error}") from None
    with Staging(target, keep) as staging:
        result, written = _write_recovered(source, staging.staged, compression)
        try:
            check_written(staging.staged, written)
        except BagError as error:
            raise BagError(f"recovery of {source} refused: {error}; nothing was replaced") from None
        if in_place:
            intact = _intact_messages(source, result.source_files)
            if written.messages < intact:
                raise BagError(
                    f"in-place recovery of {source} refused: the new bag would hold "
                    f"{written.messages} messages, fewer than the {intact} of the input's intact "
                    "chunks; the original is untouched"
                )
        staging.commit()
    result.output = target
    result.kept_original = keep
    return result
