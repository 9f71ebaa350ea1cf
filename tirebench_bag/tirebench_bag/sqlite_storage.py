"""Bags in SQLite storage (``.db3``), read through ``rosbags``: their messages in the form the
MCAP reader gives (:class:`.file_scan.FileScan`), so that they are decoded the same way."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .decoding import Gathered
from .file_scan import ChannelInfo, FileScan, MessageTable
from .mcap_files import FileReport


def _scan_of_messages(
    path: Path, channel: ChannelInfo, datas: list[bytes], times: list[int]
) -> FileScan:
    """A FileScan holding messages that come from elsewhere (a SQLite bag read by rosbags)."""
    joined = b"".join(datas)
    lengths = np.fromiter((len(d) for d in datas), dtype=np.int64, count=len(datas))
    offsets = (
        np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64) if len(datas) else lengths
    )
    scan = FileScan(path=path, complete=True, size=len(joined))
    scan.buffers = [np.frombuffer(joined, dtype=np.uint8)]
    scan.channels = {channel.id: channel}
    stamp = np.array(times, dtype=np.int64)
    scan.messages = MessageTable(
        np.full(len(datas), channel.id, dtype=np.uint16),
        np.zeros(len(datas), np.uint32),
        stamp,
        stamp.copy(),
        np.zeros(len(datas), np.int32),
        offsets,
        lengths,
    )
    return scan


def load_sqlite(
    directory: Path, files: list[Path], topics: set[str] | None
) -> tuple[dict[str, Gathered], list[FileReport]]:
    """Every topic of the SQLite bag with the messages of ``topics`` (None: all), and a report
    per file."""
    from rosbags.rosbag2 import Reader  # noqa: PLC0415 — +75 ms on every import; only SQLite needs it

    by_topic: dict[str, Gathered] = {}
    with Reader(directory) as reader:
        received: dict[int, tuple[list[bytes], list[int]]] = {}
        channels: dict[int, ChannelInfo] = {}
        for connection in reader.connections:
            channels[connection.id] = ChannelInfo(
                id=connection.id,
                topic=connection.topic,
                message_encoding="cdr",
                metadata={"topic_type_hash": connection.digest or ""},
                schema_name=connection.msgtype,
                schema_encoding="ros2msg" if connection.msgdef.format.name == "MSG" else "ros2idl",
                schema_text=connection.msgdef.data,
            )
            by_topic.setdefault(connection.topic, Gathered(channels[connection.id]))
            received[connection.id] = ([], [])
        wanted = [c for c in reader.connections if topics is None or c.topic in topics]
        for connection, timestamp, data in reader.messages(connections=wanted):
            received[connection.id][0].append(bytes(data))
            received[connection.id][1].append(timestamp)
        for connection_id, (datas, times) in received.items():
            if datas:
                channel = channels[connection_id]
                scan = _scan_of_messages(directory, channel, datas, times)
                by_topic[channel.topic].pieces.append((scan, scan.messages))
        count = sum(len(g) for g in by_topic.values())
        reports = [
            FileReport(
                p.name, True, 0, count if index == 0 else 0, p.stat().st_size, p.stat().st_size
            )
            for index, p in enumerate(files)
        ]
    return by_topic, reports
