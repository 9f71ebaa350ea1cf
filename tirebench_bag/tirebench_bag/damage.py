"""What the reader found damaged in a file: which part, why, and what it held."""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass


def _time(ns: int | None) -> str:
    if ns is None:
        return "?"
    try:
        return _dt.datetime.fromtimestamp(ns / 1e9, tz=_dt.UTC).strftime("%Y-%m-%d %H:%M:%S.%f")
    except (OverflowError, OSError, ValueError):
        return f"{ns} ns"


@dataclass
class Damage:
    """Something in a file that failed its checksum or its structure.

    Attributes:
        file: the file's name.
        what: ``chunk``, ``records`` (bytes skipped), ``metadata``, ``data section``, ``summary``,
            ``file`` (a file of a split bag that is missing).
        reason: why it is considered damaged.
        start, end: the damaged byte range.
        chunk: the chunk's number in the file (0-based), when known.
        log_start, log_end: the chunk's log-time range [ns] (from its header or the summary's
            chunk index; not covered by a CRC, so indicative).
        messages_lost: messages the damaged part held, when known (from the chunk's message
            indexes, which no CRC covers, or the summary's statistics).
        content: whether messages or metadata the tools use may be lost or wrong (False: the
            damage is in records that carry no data, e.g. message indexes or the summary).
    """

    file: str
    what: str
    reason: str
    start: int = 0
    end: int = 0
    chunk: int | None = None
    log_start: int | None = None
    log_end: int | None = None
    messages_lost: int | None = None
    content: bool = True

    def describe(self) -> str:
        if self.what == "file":
            where = self.file
        elif self.what == "chunk":
            chunk = self.chunk if self.chunk is not None else "?"
            where = f"{self.file} chunk {chunk} (bytes {self.start}-{self.end}"
            where += f", log time {_time(self.log_start)}-{_time(self.log_end)} UTC)"
        else:
            where = f"{self.file} {self.what} (bytes {self.start}-{self.end})"
        lost = ""
        if self.content:
            lost = (
                "; no messages lost"
                if self.messages_lost == 0 and self.what == "metadata"
                else f"; {self.messages_lost} messages lost"
                if self.messages_lost is not None
                else "; messages lost: unknown"
            )
        return f"{where}: {self.reason}{lost}"
