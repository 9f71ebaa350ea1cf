"""Self-describing chunks: the Schema and Channel records each chunk needs, written into it.

The ``mcap`` library writes each Schema and Channel record once, into the chunk that is open when
it is registered; a reader of any later chunk then depends on that one chunk (or the summary).
:class:`ChunkDefinitions` keeps every registered definition and which of them the chunk being
filled holds, and writes a channel's Schema and Channel records into the chunk before its first
message there — so every chunk holds the definitions of its messages, and any intact chunk can
be read alone.  Their bytes are counted apart (:attr:`ChunkDefinitions.size`): a chunk's size
limit is on its messages, as without them.

It works on the library's chunk builder (``ChunkBuilder.add_schema``/``add_channel`` and the
builder's buffer, a ``BytesIO`` the library replaces with a new one for every chunk, which is how
a new chunk is told); :attr:`ChunkDefinitions.enabled` is False when that state is not there.
"""

from __future__ import annotations

from io import BytesIO
from typing import TYPE_CHECKING

from mcap.records import Channel, Schema

if TYPE_CHECKING:  # a private module: imported at run time by mcap's Writer only
    from mcap._chunk_builder import ChunkBuilder


class ChunkDefinitions:
    """The definitions of a file and those the chunk being filled holds (module docstring).

    Args:
        chunk: the library writer's chunk builder (None: the file is not chunked).
    """

    def __init__(self, chunk: ChunkBuilder | None) -> None:
        self._chunk = chunk
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.described: BytesIO | None = None  # the chunk buffer the sets below describe
        self._held_schemas: set[int] = set()
        self.held_channels: set[int] = set()
        self.size = 0  # bytes of definitions in the chunk being filled

    @property
    def enabled(self) -> bool:
        return self.buffer() is not None

    def buffer(self) -> BytesIO | None:
        """The buffer of the chunk being filled (None: no chunk builder to write into)."""
        buffer = getattr(getattr(self._chunk, "record_writer", None), "_buffer", None)
        return buffer if isinstance(buffer, BytesIO) else None

    def current(self) -> BytesIO | None:
        """:meth:`buffer`, with what the chunk holds forgotten when it is a new chunk."""
        buffer = self.buffer()
        if buffer is not self.described:
            self.described = buffer
            self._held_schemas.clear()
            self.held_channels.clear()
            self.size = 0
        return buffer

    def registered(self, record: Schema | Channel, before: BytesIO | None, position: int) -> None:
        """The library registered ``record``, writing it into the chunk buffer ``before`` from
        ``position`` on: it is held by the chunk being filled unless the library finished that
        chunk right after."""
        if isinstance(record, Schema):
            self.schemas[record.id] = record
        else:
            self.channels[record.id] = record
        if before is None or self.current() is not before:
            return
        (self._held_schemas if isinstance(record, Schema) else self.held_channels).add(record.id)
        self.size += before.tell() - position

    def need_schema(self, schema_id: int) -> None:
        """Write schema ``schema_id`` into the chunk being filled unless it holds it."""
        buffer = self.current()
        if buffer is None or schema_id == 0 or schema_id in self._held_schemas:
            return
        schema = self.schemas.get(schema_id)
        if schema is not None and self._chunk is not None:
            start = buffer.tell()
            self._chunk.add_schema(schema)
            self._held_schemas.add(schema_id)
            self.size += buffer.tell() - start

    def need(self, channel_id: int) -> None:
        """Write the Schema and Channel records of ``channel_id`` into the chunk being filled,
        unless it holds them."""
        buffer = self.current()
        if buffer is None or channel_id in self.held_channels:
            return
        channel = self.channels.get(channel_id)
        if channel is None or self._chunk is None:
            return  # not registered: the library's add_message is the one to refuse it
        self.need_schema(channel.schema_id)
        start = buffer.tell()
        self._chunk.add_channel(channel)
        self.held_channels.add(channel_id)
        self.size += buffer.tell() - start
