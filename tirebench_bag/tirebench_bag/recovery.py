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

In place (``in_place=True``) the original files are replaced only when the
new bag reads back with every message of the input's intact chunks; when the
input was damaged they are kept beside it, in ``<bag>.damaged-original/``.
"""

from __future__ import annotations

import shutil
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from .damage import Damage
from .errors import BagError
from .mcap_files import FileReport
from .qos import parse_qos_profiles
from .raw_messages import read_raw
from .reader import scan_mcap
from .run_metadata import (
    COUNTS_RECORD,
    RECOVERY_RECORD,
    RUN_RECORD,
    ReceptionCounts,
    step_reader,
    to_custom_data,
)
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
        if self.kept_original is not None:
            lines.append(f"  the damaged original files are kept in {self.kept_original}")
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


def _write_recovered(source: Path, output: Path, compression: str) -> RecoveryResult:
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
    records: list[tuple[str, dict[str, str]]] = []
    for (
        name,
        record,
    ) in raw.metadata_records:  # each file repeats the records of the files before it
        if name != "rosbag2" and (name, record) not in records:
            records.append((name, record))
    runs = [r for name, r in records if name == RUN_RECORD]
    if runs:
        custom.update(
            to_custom_data(runs[-1])
        )  # the CRC-checked record, not the unchecked metadata.yaml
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
            steps[topic] = step_reader(channel.schema_name, channel.schema_text)
        for name, record in records:
            if name != RECOVERY_RECORD:
                writer.add_file_metadata(name, record)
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
            writer.add_file_metadata(COUNTS_RECORD, counts.to_record())
        writer.set_custom_data("tirebench.recovered_from", str(source))
        if raw.damage:
            lost = [d.messages_lost for d in raw.damage]
            summary = {
                "recovered_from": str(source),
                "damage": "; ".join(d.describe() for d in raw.damage),
                "messages_lost": (
                    str(sum(n for n in lost if n is not None))
                    if all(n is not None for n in lost)
                    else "unknown"
                ),
            }
            writer.add_file_metadata(RECOVERY_RECORD, summary)
            writer.set_custom_data("tirebench.recovery_damage", summary["damage"])
            writer.set_custom_data("tirebench.recovery_messages_lost", summary["messages_lost"])
    finally:
        writer.close()
    return RecoveryResult(
        source, output, len(raw.messages), raw.files, list(raw.damage), warnings=list(raw.warnings)
    )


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
        in_place: replace ``source``'s files by the recovered bag instead.
        compression: chunk compression of the new bag.

    Raises:
        BagError: ``output`` exists, both ``output`` and ``in_place`` given, nothing recoverable, or
            (in place) the new bag would hold fewer messages than the input's intact chunks.
    """
    source = Path(source)
    if in_place and output is not None:
        raise BagError("give either an output directory or in_place, not both")
    if not in_place:
        target = (
            Path(output) if output is not None else source.with_name(source.name + "_recovered")
        )
        if target.exists() and (not target.is_dir() or any(target.iterdir())):
            raise BagError(
                f"bag directory {target} already exists and is not empty; choose a new output"
            )
        return _write_recovered(source, target, compression)
    if not source.is_dir():
        raise BagError(f"in-place recovery needs a bag directory, {source} is not one")
    with tempfile.TemporaryDirectory(prefix=".tirebench-recover-", dir=source.parent) as scratch:
        staged = Path(scratch) / source.name  # same name: the files get the right names
        result = _write_recovered(source, staged, compression)
        written = sum(
            r.messages_read for r in (scan_mcap(f, ()) for f in sorted(staged.glob("*.mcap")))
        )
        intact = _intact_messages(source, result.source_files)
        if written < intact:
            raise BagError(
                f"in-place recovery of {source} refused: the new bag would hold {written} "
                "messages, "
                f"fewer than the {intact} of the input's intact chunks; the original is untouched"
            )
        if result.damage:
            keep = source.with_name(source.name + ".damaged-original")
            if keep.exists():
                raise BagError(
                    f"in-place recovery of {source} refused: {keep} (where the damaged original "
                    "would "
                    "be kept) already exists"
                )
            keep.mkdir()
            result.kept_original = keep
        for old in [*source.glob("*.mcap"), source / "metadata.yaml"]:
            if old.exists():
                if result.kept_original is not None:
                    shutil.move(str(old), result.kept_original / old.name)
                else:
                    old.unlink()
        for new in staged.iterdir():
            shutil.move(str(new), source / new.name)
    result.output = source
    return result
