"""The MCAP files of one bag read together: each scanned (:func:`.reader.scan_mcap`), one run per
bag checked, the damage policy applied, and how each file was read (:class:`FileReport`).

One run per bag: the files of a directory must carry one run identity (``run_id`` of their
``tirebench_run`` records); files of different runs, or a file without an identity beside another
file, are refused (:class:`.errors.MixedRunsError`).  A single file without an identity is read.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .damage import Damage
from .errors import BagError, DamagedBagError, MixedRunsError
from .file_scan import FileScan
from .reader import scan_mcap
from .run_metadata import RUN_RECORD
from .storage import index_key, missing_split_files

DAMAGE_POLICIES = ("refuse", "skip")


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
    topic_messages: dict[str, int] = field(default_factory=dict)  # of them, by topic

    @classmethod
    def of(cls, scan: FileScan, run_id: str = "") -> FileReport:
        by_topic: dict[str, int] = {}
        for channel_id, count in scan.channel_messages.items():
            channel = scan.channels.get(channel_id)
            if channel is not None:
                by_topic[channel.topic] = by_topic.get(channel.topic, 0) + count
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
            by_topic,
        )


def records_named(scans: list[FileScan], name: str) -> list[dict[str, str]]:
    """The maps of every metadata record ``name`` of the files, in file order."""
    return [
        record for scan in scans for record_name, record in scan.metadata if record_name == name
    ]


def recovery_message(path: Path, reports: list[FileReport], has_metadata: bool) -> str:
    """The warning for a bag that was not closed: what its complete chunks hold (every topic,
    whichever were loaded) and how to repair it."""
    readable = sum(r.messages_intact for r in reports)
    parts = []
    if not has_metadata:
        parts.append(
            "it has no usable metadata.yaml (the recorder did not close it, or it is unreadable)"
        )
    for report in reports:
        if not report.complete:
            parts.append(
                f"its file {report.name} ends without a summary (read {report.chunks} complete "
                f"chunks, {report.bytes_read} of {report.size} bytes; the chunk being written "
                "when it stopped is lost)"
            )
    return (
        f"bag {path} was cut short: {'; '.join(parts)}. {readable} messages are readable in its "
        f"complete chunks. Rewrite it as a complete bag with: tirebench recover {path}"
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
        [f for f in sorted(directory.glob("*.mcap"), key=index_key) if f.resolve() not in listed]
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
    for scan in scans:
        notes += [f"bag {directory}: {note}" for note in scan.notes]
    lost = [d for scan in scans for d in scan.content_damage]
    if whole_directory:
        present = ", ".join(f.name for f in files)
        lost = [
            Damage(
                name,
                "file",
                f"missing from the directory, which has {present} (a split bag's files are "
                "numbered from _0 without gaps): what it held is absent",
            )
            for name in missing_split_files(files)
        ] + lost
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
