"""What one MCAP file held, as the reader (:mod:`.reader`) found it: channels, metadata records,
the kept messages as arrays over their payload buffers, and what was damaged."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .damage import Damage


@dataclass
class ChannelInfo:
    """A channel with its schema."""

    id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]
    schema_name: str
    schema_encoding: str
    schema_text: str


@dataclass
class MessageTable:
    """Every kept message of one file, in file order, as arrays.

    ``buffer[i]`` indexes :attr:`FileScan.buffers`; the payload of message i
    is ``buffers[buffer[i]][offset[i]:offset[i] + length[i]]``.
    """

    channel: np.ndarray
    sequence: np.ndarray
    log_time: np.ndarray
    publish_time: np.ndarray
    buffer: np.ndarray
    offset: np.ndarray
    length: np.ndarray

    @classmethod
    def empty(cls) -> MessageTable:
        return cls(
            *(
                np.zeros(0, dtype=d)
                for d in (np.uint16, np.uint32, np.int64, np.int64, np.int32, np.int64, np.int64)
            )
        )

    def __len__(self) -> int:
        return len(self.channel)

    def select(self, mask: np.ndarray) -> MessageTable:
        return MessageTable(*(getattr(self, f)[mask] for f in self.__dataclass_fields__))

    @classmethod
    def concatenate(cls, tables: list[MessageTable]) -> MessageTable:
        if not tables:
            return cls.empty()
        return cls(
            *(np.concatenate([getattr(t, f) for t in tables]) for f in cls.__dataclass_fields__)
        )


@dataclass
class FileScan:
    """What one MCAP file held.

    Attributes:
        path: the file.
        complete: the file ends with a footer and the closing magic.
        chunks: complete chunks read.
        bytes_read: offset just past the last complete record.
        size: the file's size.
        error: why reading stopped early (None when complete).
        profile: the MCAP header's profile.
        library: the MCAP header's library (which writer wrote the file).
        channels: by channel id.
        metadata: MCAP metadata records (name, map), in file order.
        buffers: the payload bytes the kept messages index, as uint8 arrays: decompressed chunks
            (or only their kept payloads, when those are a small part of the chunk), and the
            message records outside chunks.
        messages: the kept messages (of the wanted topics), file order.
        damage: what failed a checksum or its structure (empty: every check passed).
        data_crc: ``verified``, ``failed``, ``absent`` (no Data End, or a CRC of 0).
        summary_crc: ``verified``, ``failed``, ``absent``.
        messages_read: messages of every topic in the intact chunks.
        messages_expected: the summary's message count (None unless its CRC verified).
        chunk_messages: messages (all topics) of each intact chunk, by chunk start offset.
        channel_messages: messages (all topics) of the intact chunks, by channel id.
        sealed_records: metadata records whose seal verified (:mod:`.mcap_format`).
        legacy_records: metadata records checked by an older writer's entry-wise checksum.
        unsealed: tirebench records without any checksum (index in :attr:`metadata`, name, start,
            end): damage in a file whose writer seals them, else records of a writer before
            checksums.
        notes: what the reader found that is not damage (records of an older writer).
    """

    path: Path
    complete: bool = False
    chunks: int = 0
    bytes_read: int = 0
    size: int = 0
    error: str | None = None
    profile: str = ""
    library: str = ""
    channels: dict[int, ChannelInfo] = field(default_factory=dict)
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    buffers: list[np.ndarray] = field(default_factory=list)
    messages: MessageTable = field(default_factory=MessageTable.empty)
    damage: list[Damage] = field(default_factory=list)
    data_crc: str = "absent"
    summary_crc: str = "absent"
    messages_read: int = 0
    messages_expected: int | None = None
    chunk_messages: dict[int, int] = field(default_factory=dict)
    channel_messages: dict[int, int] = field(default_factory=dict)
    sealed_records: int = 0
    legacy_records: int = 0
    unsealed: list[tuple[int, str, int, int]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def content_damage(self) -> list[Damage]:
        """Damage that loses or may falsify data (not only index or summary records)."""
        return [d for d in self.damage if d.content]

    @property
    def message_count(self) -> int:
        return len(self.messages)

    def payload(self, index: int) -> memoryview:
        """The CDR bytes of message ``index`` of :attr:`messages`."""
        m = self.messages
        start = int(m.offset[index])
        # ndarray.data: the array's buffer (a memoryview; numpy's 3.11 stubs lack __buffer__).
        return self.buffers[int(m.buffer[index])].data[start : start + int(m.length[index])]
