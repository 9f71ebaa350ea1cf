"""What a recovery wrote, and the read-back check that the bag on disk holds exactly that.

:class:`Written` is filled while :func:`.recovery.recover_bag` writes: every message (topic,
times, sequence number, bytes) into a digest, the count per topic, every metadata record and
every topic's type.  :func:`check_written` then reads the new bag back through the same reader
every tool uses (:func:`.raw_messages.read_raw`, every checksum verified) and compares; recovery
reports success, or replaces anything, only after it passed.
"""

from __future__ import annotations

import hashlib
import struct
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from .errors import BagError
from .mcap_format import RECORD_CRC_KEY
from .raw_messages import read_raw

_HEADER = struct.Struct("<IqqIQ")  # topic length, log time, publish time, sequence, data length


@dataclass
class Written:
    """What a recovery wrote into a bag (module docstring).

    The messages enter a BLAKE2b digest in the order written, each as its topic, times,
    sequence number and bytes with their lengths; the new bag is one file written in that
    order, so reading it back gives them in the same order.
    """

    messages: int = 0
    by_topic: dict[str, int] = field(default_factory=dict)
    records: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    topics: dict[str, str] = field(default_factory=dict)
    _digest: hashlib.blake2b = field(default_factory=lambda: hashlib.blake2b(digest_size=16))
    _names: dict[str, bytes] = field(default_factory=dict)

    @property
    def digest(self) -> str:
        return self._digest.hexdigest()

    def message(
        self,
        topic: str,
        log_time: int,
        publish_time: int,
        sequence: int,
        data: bytes | memoryview,
    ) -> None:
        self.messages += 1
        self.by_topic[topic] = self.by_topic.get(topic, 0) + 1
        name = self._names.get(topic)
        if name is None:
            name = self._names[topic] = topic.encode()
        self._digest.update(_HEADER.pack(len(name), log_time, publish_time, sequence, len(data)))
        self._digest.update(name)
        self._digest.update(data)

    def record(self, name: str, record: dict[str, str]) -> None:
        self.records.append(
            (name, {str(k): str(v) for k, v in record.items() if k != RECORD_CRC_KEY})
        )


def read_back(bag: Path) -> Written:
    """What ``bag`` holds, read as every tool reads it, in :class:`Written`'s terms.

    Raises:
        BagError: the bag is not complete, or any part of it is damaged or fails a checksum.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # kept in raw.warnings
        raw = read_raw(bag, damaged="refuse")
    problems = [
        f"{f.name} is not complete ({f.error or 'no summary'})" for f in raw.files if not f.complete
    ]
    problems += [d.describe() for f in raw.files for d in f.damage]
    problems += [
        f"{f.name} data-section CRC {f.data_crc}" for f in raw.files if f.data_crc != "verified"
    ]
    if raw.info is None:
        problems.append("it has no usable metadata.yaml")
    if problems:
        raise BagError("; ".join(problems))
    found = Written(topics={topic: c.schema_name for topic, c in raw.channels.items()})
    for message in raw.messages:
        found.message(
            message.topic, message.log_time, message.publish_time, message.sequence, message.data
        )
    for name, record in raw.metadata_records:
        if name != "rosbag2":
            found.record(name, record)
    return found


def check_written(bag: Path, written: Written) -> None:
    """``bag`` read back holds exactly what was ``written`` (module docstring).

    Raises:
        BagError: it does not; the message says what differs.
    """
    try:
        found = read_back(bag)
    except BagError as error:
        raise BagError(f"the bag written does not read back intact: {error}") from None
    differences = []
    if found.by_topic != written.by_topic:
        differences.append(f"messages per topic {found.by_topic}, written {written.by_topic}")
    elif found.digest != written.digest:
        differences.append("the messages' times, sequence numbers or bytes differ")
    if found.topics != written.topics:
        differences.append(f"topics {found.topics}, written {written.topics}")
    if found.records != written.records:
        names = [name for name, _ in found.records]
        differences.append(
            f"metadata records {names}, written {[name for name, _ in written.records]}"
            if names != [name for name, _ in written.records]
            else "a metadata record's entries differ"
        )
    if differences:
        raise BagError("the bag written does not read back as written: " + "; ".join(differences))
