"""What a file says as a whole once its data section was walked (:class:`.walk.Walk`).

In this order: tirebench records without a checksum (damage where the file's writer seals
them, else a note that the file predates seals); message records outside chunks (data of an
unchunked file, damaged opcodes in a chunked one); chunks the verified summary lists but the walk
did not find; a data-section CRC that failed, and whether the damage found explains it; the
summary's own CRC, its message count, and which of its chunks or metadata records a skipped byte
range held; messages whose channel was defined in a damaged chunk; whether the file is complete;
and, when the verified statistics allow, how many messages the one damaged part lost.
"""

from __future__ import annotations

from .damage import Damage
from .mcap_format import writer_seals
from .walk import Walk


def finish(walk: Walk) -> None:
    """Add what the whole file says to the walk's scan (see module docstring)."""
    _unsealed_records(walk)
    _loose_messages(walk)
    summary = walk.summary
    if summary is not None and summary.crc == "verified":
        _chunks_not_found(walk)
    if walk.scan.data_crc == "failed":
        _data_crc_failed(walk)
    if summary is not None:
        walk.scan.summary_crc = summary.crc
        if summary.crc == "failed":
            walk.damaged(
                "summary",
                "summary CRC mismatch (the summary is not used: the tools read the data section)",
                summary.start,
                walk.scan.size,
                content=False,
            )
        if summary.crc == "verified":
            walk.scan.messages_expected = summary.message_count
            for damage in walk.scan.damage:
                if damage.what == "records":
                    _place_in_summary(walk, damage)
    # A Data End without an intact footer: cut short while the summary was written (or a damaged
    # footer); not complete, and the truncation warning says so.
    if walk.scanner.orphans:
        walk.damaged(
            "channels",
            f"{walk.scanner.orphans} messages of intact chunks belong to channels whose "
            "definition was in a damaged chunk: they cannot be decoded",
            0,
            0,
            messages_lost=walk.scanner.orphans,
        )
    walk.scan.complete = walk.data_end is not None and summary is not None
    _lost_per_statistics(walk)


def _loose_messages(walk: Walk) -> None:
    scan = walk.scan
    if walk.loose and walk.chunk_number:
        # A chunked file keeps its messages in chunks (ours and rosbag2's do): a message record
        # outside them is a damaged opcode, not data.
        scan.messages_read -= len(walk.loose)
        walk.damaged(
            "records",
            f"{len(walk.loose)} message records outside chunks in a chunked file (damaged "
            "opcodes): not used",
            walk.loose[0][0],
            walk.loose[-1][0],
            messages_lost=0,
        )
        walk.loose = []
    try:
        walk.flush_loose()
    except (IndexError, ValueError) as error:
        walk.damaged(
            "records",
            f"message records outside chunks do not parse ({error}): not used",
            walk.loose[0][0],
            walk.loose[-1][0],
        )


def _chunks_not_found(walk: Walk) -> None:
    assert walk.summary is not None
    covered = [(d.start, d.end) for d in walk.scan.damage]
    for number, index in enumerate(walk.summary.chunks):
        offset = index.chunk_start_offset
        if offset in walk.scan.chunk_messages or any(
            a <= offset < max(b, a + 1) for a, b in covered
        ):
            continue
        walk.damaged(
            "chunk",
            "listed in the verified summary but not found in the data section (its "
            "record header is damaged)",
            offset,
            offset + index.chunk_length,
            chunk=number,
            log_start=index.message_start_time,
            log_end=index.message_end_time,
        )


def _data_crc_failed(walk: Walk) -> None:
    unverified = walk.scanner.unverified_records
    own = not unverified
    explained = bool(walk.scan.content_damage)
    walk.damaged(
        "data section",
        "data-section CRC mismatch"
        + (
            " (the damage above, and perhaps records that carry no data)"
            if own and explained
            else ": every chunk and tirebench record verifies on its own, so the damage is "
            "in records that "
            "carry no data (message indexes, ...)"
            if own
            else f": {unverified} records outside chunks have no "
            "checksum of their own "
            "and may be damaged"
        ),
        0,
        walk.data_end or 0,
        content=not own,
    )


def _place_in_summary(walk: Walk, damage: Damage) -> None:
    """Which chunks and metadata records of the verified summary a skipped byte range held."""
    assert walk.summary is not None
    inside = [
        (i, c)
        for i, c in enumerate(walk.summary.chunks)
        if damage.start <= c.chunk_start_offset < damage.end
    ]
    metadata = [o for o in walk.summary.metadata_offsets if damage.start <= o < damage.end]
    if not inside and not metadata:
        damage.content = False
        damage.reason += " (per the verified summary it held no chunk and no metadata record)"
    if inside:
        damage.chunk = inside[0][0]
        damage.log_start = min(c.message_start_time for _, c in inside)
        damage.log_end = max(c.message_end_time for _, c in inside)
        damage.reason += (
            f" (it held chunk {inside[0][0]}"
            if len(inside) == 1
            else f" (it held chunks {inside[0][0]}-{inside[-1][0]}"
        ) + " of the summary)"


def _lost_per_statistics(walk: Walk) -> None:
    scan = walk.scan
    if scan.messages_expected is not None and scan.content_damage:
        lost = scan.messages_expected - scan.messages_read
        unknown = [d for d in scan.content_damage if d.what in ("chunk", "records")]
        if len(unknown) == 1 and lost >= 0:
            unknown[0].messages_lost = lost  # the verified statistics say it exactly


def _unsealed_records(walk: Walk) -> None:
    scan = walk.scan
    if writer_seals(scan.library) or scan.sealed_records:
        # This writer seals every tirebench record: one without its seal lost it to damage.
        for _, name, start, end in scan.unsealed:
            walk.damaged(
                "metadata",
                f"metadata record {name!r} has no record_crc32, which every tirebench record "
                "of this file's writer carries (damage removed it): dropped",
                start,
                end,
                messages_lost=0,
            )
        dropped = {index for index, *_ in scan.unsealed}
        scan.metadata = [r for i, r in enumerate(scan.metadata) if i not in dropped]
        return
    if scan.legacy_records or scan.unsealed:
        parts = []
        if scan.legacy_records:
            parts.append(f"{scan.legacy_records} checked entry by entry")
        if scan.unsealed:
            parts.append(f"{len(scan.unsealed)} without any checksum")
        writer = f"by {scan.library!r}" if scan.library else "by an older writer"
        scan.notes.append(
            f"{walk.name} was written {writer}, before tirebench records were sealed whole: its "
            f"tirebench records are read as they are ({', '.join(parts)})"
        )
