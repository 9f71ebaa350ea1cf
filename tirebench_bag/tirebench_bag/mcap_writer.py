"""The ``mcap`` library's Writer as the bag writer uses it: straight to the OS, and fast per
message.

- :class:`UnbufferedFile`: file writes bypass Python's buffering, so every finished chunk is in
  the operating system's hands at once (a process killed with SIGKILL loses only the chunk being
  filled), and a failed write leaves the file on a record boundary.
- :class:`FastMessageWriter`: the library's Writer with an ``add_message`` that writes the same
  bytes ≈ 20× faster, guarded by the ``mcap`` release it was checked against
  (:data:`FAST_PATH_MCAP_VERSION`), and with self-describing chunks (:mod:`.chunk_definitions`):
  every chunk holds the Schema and Channel records of the messages in it, so any intact chunk can
  be read alone.
"""

from __future__ import annotations

import importlib.metadata
import os
from collections.abc import Callable
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mcap.records import Channel, MessageIndex, Schema, Statistics
from mcap.writer import CompressionType, Writer

from .chunk_definitions import ChunkDefinitions
from .mcap_format import MESSAGE, MESSAGE_PREFIX

if TYPE_CHECKING:  # a private module: imported at run time by mcap's Writer only
    from mcap._chunk_builder import ChunkBuilder


class UnbufferedFile:
    """A file the ``mcap`` writer writes straight to the OS (no user-space buffer)."""

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._position = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        try:
            while view:
                written = os.write(self._fd, view)
                view = view[written:]
        except OSError:
            # Each write is whole records: cut the partial one off, so the file ends on a record
            # boundary (a reader then sees a file cut short, not a damaged record).
            try:
                os.ftruncate(self._fd, self._position)
            except OSError:
                pass
            raise
        self._position += len(data)
        return len(data)

    def tell(self) -> int:
        return self._position

    def flush(self) -> None:
        """Nothing is buffered here; the data is already in the OS."""

    def sync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


class FastMessageWriter(Writer):
    """``mcap``'s Writer, with a faster ``add_message`` that writes the same bytes.

    The library builds a ``Message`` object and writes it field by field
    (≈ 20 µs per message here), which alone would cap a Python recorder near
    the bench's own message rate.  This path packs the record header with one
    ``struct`` call into the library's own chunk buffer and updates the
    library's own statistics and message index, so chunking, compression,
    indexes and the summary stay the library's.  It uses the writer's private
    state, checked against one ``mcap`` release (:data:`FAST_PATH_MCAP_VERSION`, the
    lock file's pin); with another release, or if that state is not there, it falls back
    to the library's ``add_message``.  ``test_bag_writer.py`` checks the two give byte-identical
    files.
    """

    def __init__(
        self,
        output: Any,  # Any: mcap's own IO[Any] (an UnbufferedFile is no IO to its annotations)
        *,
        chunk_size: int = 1024 * 1024,
        compression: CompressionType = CompressionType.ZSTD,
        enable_data_crcs: bool = False,
        fast: bool = True,
    ) -> None:
        super().__init__(
            output,
            chunk_size=chunk_size,
            compression=compression,
            enable_data_crcs=enable_data_crcs,
        )
        # Name-mangled private state of mcap's Writer (see the class docstring for why).
        chunk = getattr(self, "_Writer__chunk_builder", None)
        stats = getattr(self, "_Writer__statistics", None)
        limit = getattr(self, "_Writer__chunk_size", None)
        finalize = getattr(self, "_Writer__maybe_finalize_chunk", None)
        self._chunk: ChunkBuilder | None = chunk
        buffer = getattr(getattr(chunk, "record_writer", None), "_buffer", None)
        self._fast: _FastState | None = None
        self._chunk_size = chunk_size
        self._definitions = ChunkDefinitions(chunk)
        if (
            fast
            and mcap_version() == FAST_PATH_MCAP_VERSION
            and chunk is not None
            and isinstance(stats, Statistics)
            and isinstance(limit, int)
            and callable(finalize)
            and isinstance(buffer, BytesIO)
        ):
            self._fast = _FastState(chunk, stats, limit, finalize)

    # mcap leaves these two unannotated: typed here, once.
    def flush(self) -> None:
        super().flush()  # type: ignore[no-untyped-call]

    def finish(self) -> None:
        super().finish()  # type: ignore[no-untyped-call]

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        before = self._before_library_write()
        position = before.tell() if before is not None else 0
        schema_id = int(super().register_schema(name, encoding, data))
        schema = Schema(id=schema_id, name=name, encoding=encoding, data=data)
        self._definitions.registered(schema, before, position)
        return schema_id

    def register_channel(
        self,
        topic: str,
        message_encoding: str,
        schema_id: int,
        metadata: dict[str, str] | None = None,
    ) -> int:
        self._definitions.need_schema(schema_id)  # the library writes the channel alone
        before = self._before_library_write()
        position = before.tell() if before is not None else 0
        values = dict(metadata or {})
        channel_id = int(super().register_channel(topic, message_encoding, schema_id, values))
        channel = Channel(
            id=channel_id,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata=values,
        )
        self._definitions.registered(channel, before, position)
        return channel_id

    @property
    def self_describing(self) -> bool:
        """Whether every chunk gets the definitions of its messages (:mod:`.chunk_definitions`)."""
        return self._definitions.enabled

    def _before_library_write(self) -> BytesIO | None:
        """Before the library writes into the chunk (and may finish it): its size limit set to
        the messages' limit plus the definitions the chunk holds.  Returns the chunk buffer."""
        buffer = self._definitions.current()
        if buffer is not None:
            # mcap's Writer compares the whole chunk with its private __chunk_size.
            setattr(self, "_Writer__chunk_size", self._chunk_size + self._definitions.size)  # noqa: B010
        return buffer

    @property
    def fast(self) -> bool:
        """Whether messages take the fast path (False: the library's ``add_message``)."""
        return self._fast is not None

    @property
    def pending_bytes(self) -> int:
        """Bytes of the chunk being filled (not yet in the file, before compression)."""
        return int(self._chunk.count) if self._chunk is not None else 0

    def add_message(
        self,
        channel_id: int,
        log_time: int,
        data: bytes | memoryview,
        publish_time: int,
        sequence: int = 0,
    ) -> None:
        fast, definitions = self._fast, self._definitions
        if fast is None:
            definitions.need(channel_id)
            self._before_library_write()
            super().add_message(channel_id, log_time, bytes(data), publish_time, sequence)
            return
        stats, chunk = fast.statistics, fast.chunk
        buffer = chunk.record_writer._buffer
        # A new chunk (the library replaces its buffer), or a channel not defined in this one.
        if buffer is not definitions.described or channel_id not in definitions.held_channels:
            definitions.need(channel_id)
        if stats.message_count == 0 or log_time < stats.message_start_time:
            stats.message_start_time = log_time
        if log_time > stats.message_end_time:
            stats.message_end_time = log_time
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        if chunk.num_messages == 0 or log_time < chunk.message_start_time:
            chunk.message_start_time = log_time
        if log_time > chunk.message_end_time:
            chunk.message_end_time = log_time
        index = chunk.message_indices.get(channel_id)
        if index is None:
            index = chunk.message_indices[channel_id] = MessageIndex(
                channel_id=channel_id, records=[]
            )
        offset = buffer.tell()
        index.records.append((log_time, offset))
        chunk.num_messages += 1
        buffer.write(
            MESSAGE_PREFIX.pack(
                MESSAGE, 22 + len(data), channel_id, sequence, log_time, publish_time
            )
        )
        buffer.write(data)
        if offset + 31 + len(data) - definitions.size > fast.chunk_size:
            self._before_library_write()  # the library's own test, on the same limit
            fast.finalize_chunk()


#: The mcap release whose private Writer state the fast message path was checked against
#: (byte-identical output, ``tests/tirebench_bringup/test_bag_writer.py``): the pin in
#: requirements/venv.lock. Another release falls back to the library's own add_message until the
#: fast path is checked against it and this is changed (the test fails on a pin that differs).
FAST_PATH_MCAP_VERSION = "1.6.0"


def mcap_version() -> str:
    """The installed ``mcap`` library's version."""
    return importlib.metadata.version("mcap")


@dataclass(frozen=True)
class _FastState:
    """The private state of mcap's Writer that the fast path updates (``mcap`` 1.6)."""

    chunk: ChunkBuilder
    statistics: Statistics
    chunk_size: int
    finalize_chunk: Callable[[], None]
