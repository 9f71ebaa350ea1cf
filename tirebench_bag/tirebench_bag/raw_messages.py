"""A bag's messages undecoded, in log-time order (replay, recovery): :func:`read_raw`."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from .damage import Damage
from .errors import BagError
from .file_scan import ChannelInfo
from .mcap_files import FileReport, read_mcap_files, recovery_message
from .metadata import BagInfo
from .storage import bag_storage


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
