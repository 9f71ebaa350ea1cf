"""Read the records of MCAP files front to back, including files cut short.

A bag whose recorder was killed has no summary, no footer and no closing
magic; ``mcap``'s indexed reader and ``rosbags`` read nothing from it.  This
reader walks the records in file order itself (:mod:`.walk`), so that it:

- keeps every message of every *complete* chunk and stops cleanly at the
  first incomplete record, reporting how far it got;
- decompresses lz4, zstd and uncompressed chunks (:mod:`.compression`);
- streams: the file is read a record at a time through a bounded window
  (:mod:`.file_source`), so memory is about one chunk plus the summary, and
  what it keeps — the messages of the wanted topics — not the file;
- does little Python work per message (:mod:`.record_scanner`): payloads stay
  in the decompressed chunk buffers as (buffer, offset, length), decoded later
  in bulk (:mod:`.cdr`);
- verifies every checksum the file carries (MCAP spec, "Chunk", "Data End",
  "Footer"): each chunk's CRC-32 over its *uncompressed* records, the
  data-section CRC of the Data End record (every byte from the magic up to
  Data End), the summary CRC of the Footer (summary section and the footer's
  own fields), and the ``record_crc32`` entry tirebench puts into its own
  metadata records (:func:`.mcap_format.record_checksum`).
  A chunk that fails is not read; the walk goes on to every later record
  (:class:`.damage.Damage` says which chunk, its log-time range and how many messages
  were lost).  A record whose length or opcode is damaged is skipped by
  resynchronising on the next plausible record (:mod:`.resync`).  Message indexes are
  never used for content: no CRC covers them (only the data-section CRC, as a whole).

What a scan holds is :class:`.file_scan.FileScan`; the summary it trusts when its CRC verifies,
:mod:`.summary`; what the whole file says at the end of the walk, :mod:`.walk_findings`.
"""

from __future__ import annotations

import struct
from collections.abc import Container
from pathlib import Path

from mcap.exceptions import McapError

from .compression import decompress
from .damage import Damage
from .errors import BagError
from .file_scan import FileScan, MessageTable
from .file_source import FileSource, ReadFailure
from .mcap_format import MAGIC
from .record_scanner import RecordScanner
from .resync import magic_damaged
from .summary import read_summary
from .walk import Walk
from .walk_findings import finish

__all__ = ["decompress", "scan_mcap"]


def scan_mcap(path: str | Path, topics: Container[str] | None = None) -> FileScan:
    """Read one MCAP file as far as it is intact, verifying its checksums (see module docstring).

    Args:
        path: the ``.mcap`` file.
        topics: keep messages of these topics only (None: all).

    Raises:
        BagError: the file is not an MCAP file at all, or cannot be read.
    """
    path = Path(path)
    try:
        with path.open("rb", buffering=0) as stream:
            return _scan(path, FileSource(stream), topics)
    except OSError as error:
        raise BagError(f"{path}: cannot be read ({error.strerror or error})") from None
    except ReadFailure as failure:
        cause = failure.error
        raise BagError(f"{path}: cannot be read ({cause.strerror or cause})") from None


def _scan(path: Path, source: FileSource, topics: Container[str] | None) -> FileScan:
    scan = FileScan(path=path, size=source.size)
    head = source.pread(0, len(MAGIC) + 9)
    if len(head) >= len(MAGIC) and not head.startswith(MAGIC):
        if not magic_damaged(head):
            raise BagError(f"{path} is not an MCAP file (it does not start with the MCAP magic)")
        scan.damage.append(
            Damage(path.name, "magic", "the opening magic is damaged", 0, len(MAGIC), content=False)
        )
    scanner = RecordScanner(scan, topics)
    summary = read_summary(source) if source.size > 2 * len(MAGIC) else None
    if summary is not None and summary.crc == "verified":
        # The summary repeats every schema and channel: messages stay decodable even when the chunk
        # that first defined their channel is damaged.
        for opcode, body in summary.definitions:
            scanner.record(opcode, body)
    walk = Walk(scan, scanner, source, summary)
    try:
        walk.run()
    except (
        EOFError,
        struct.error,
        ValueError,
        RuntimeError,
        OSError,
        BagError,
        McapError,
    ) as error:
        scan.error = f"{type(error).__name__}: {error}"
    finish(walk)
    scan.messages = MessageTable.concatenate(scanner.tables)
    if not scan.messages.channel.size:
        scan.messages = MessageTable.empty()
    if scan.complete:
        scan.bytes_read = scan.size
    return scan
