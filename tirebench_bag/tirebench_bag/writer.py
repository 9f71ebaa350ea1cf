"""Write a rosbag2-layout bag: a directory of MCAP files plus ``metadata.yaml``.

What goes into the files is what Jazzy's rosbag2 MCAP storage writes
(rosbag2_storage_mcap ``mcap_storage.cpp``):

- MCAP header with profile ``ros2``;
- per type a schema named ``pkg/msg/Type``, encoding ``ros2msg``, data the
  ``.msg`` text with its dependencies (:mod:`.message_definitions`);
- per topic a channel with message encoding ``cdr`` and metadata
  ``offered_qos_profiles`` (YAML string, :mod:`.qos`) and ``topic_type_hash``;
- messages with log_time = receive time and publish_time = the message's
  own stamp (the caller supplies both), CDR bytes as received;
- chunked, each chunk compressed (lz4 by default; zstd needs the
  ``zstandard`` module, which the ``mcap`` library uses), with message
  indexes, chunk indexes, statistics and summary offsets at the end;
- at each file's close an MCAP metadata record ``rosbag2`` whose
  ``serialized_metadata`` is the bag's metadata document.

Files are named ``<directory name>_<n>.mcap`` like rosbag2's, and a new file
is started when the current one exceeds ``max_file_duration`` or
``max_file_size`` (rosbag2's ``--max-bag-duration`` / ``--max-bag-size``).
``metadata.yaml`` is written at :meth:`BagWriter.close` only, as rosbag2 does.

Crash safety: file writes bypass Python's buffering, so every finished chunk
is in the operating system's hands at once; a process killed with SIGKILL
loses only the chunk being filled.  :meth:`BagWriter.flush` ends that chunk
early (the recorder calls it periodically to bound the loss in time).

No rclpy here.
"""

from __future__ import annotations

import errno as errno_codes
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from mcap.writer import CompressionType

from .compression import ZSTANDARD_INSTALLED
from .errors import BagError
from .mcap_format import SEALING_LIBRARY, is_ours, sealed_entries
from .mcap_writer import FastMessageWriter, UnbufferedFile
from .message_definitions import full_definition_text, normalize_type_name, type_description_hash
from .metadata import BagInfo, FileInfo, TopicInfo
from .qos import dump_qos_profiles, qos_to_dict

COMPRESSIONS = ("lz4", "zstd", "none")
#: The MCAP header's ``library``: it says the file's tirebench records are sealed
#: (:func:`.mcap_format.writer_seals`).
LIBRARY = f"{SEALING_LIBRARY} (mcap-python)"


def _compression(name: str) -> CompressionType:
    if name not in COMPRESSIONS:
        raise BagError(f"compression {name!r} is not one of {', '.join(COMPRESSIONS)}")
    if name == "zstd":
        if not ZSTANDARD_INSTALLED:  # the mcap writer's zstd backend
            raise BagError(
                "zstd chunk compression needs the 'zstandard' package, which is not "
                "installed here; use compression lz4 (default) or none"
            )
        return CompressionType.ZSTD
    return CompressionType.LZ4 if name == "lz4" else CompressionType.NONE


@dataclass
class _Topic:
    info: TopicInfo
    definition: str
    qos_text: str


@dataclass
class _OpenFile:
    path: Path
    stream: UnbufferedFile
    writer: FastMessageWriter
    channels: dict[int, int] = field(default_factory=dict)  # topic id -> channel id
    schemas: dict[str, int] = field(default_factory=dict)  # type name -> schema id
    message_count: int = 0
    first_time: int | None = None
    last_time: int | None = None


class BagWriteError(BagError):
    """The bag could not be written (disk full, I/O error): what was written before is kept.

    Attributes:
        errno: the OS error number (``errno.ENOSPC`` for a full disk).
    """

    def __init__(self, message: str, errno: int | None) -> None:
        self.errno = errno
        super().__init__(message)


RESERVE_FILE = ".tirebench-reserve"


class BagWriter:
    """A rosbag2 bag directory being written (see module docstring).

    Args:
        path: the bag directory; must not exist or be empty.
        compression: chunk compression, one of ``lz4``, ``zstd``, ``none``.
        chunk_size: uncompressed chunk size [bytes] at which a chunk is closed.
        max_file_duration: start a new file after this much log time [s] (None: never).
        max_file_size: start a new file once the current one reaches this size [bytes].
        custom_data: initial ``metadata.yaml`` custom_data entries.
        ros_distro: ``ros_distro`` of the metadata.
        fast_messages: use the fast message path (False: the ``mcap`` library's own).
        reserve: bytes kept on disk in a placeholder file, given back when a write fails (a full
            disk), so that ``metadata.yaml`` can still be written at :meth:`close`.

    A write that fails (``OSError``: ENOSPC, EIO, ...) raises :class:`BagWriteError`; the file then
    ends at its last complete record (what was written before stays readable), later writes are
    refused, and :meth:`close` writes ``metadata.yaml`` with ``tirebench.write_error`` saying what
    happened (the MCAP file is left without summary: ``tirebench recover`` completes it).

    Raises:
        BagError: the directory exists and is not empty, or an option is invalid.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        compression: str = "lz4",
        chunk_size: int = 1 << 20,
        max_file_duration: float | None = None,
        max_file_size: int | None = None,
        custom_data: Mapping[str, str] | None = None,
        ros_distro: str = "jazzy",
        fast_messages: bool = True,
        reserve: int = 0,
    ) -> None:
        self.path = Path(path)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise BagError(
                f"bag directory {self.path} already exists and is not empty; choose a new output"
            )
        if chunk_size <= 0:
            raise BagError(f"chunk_size must be a positive number of bytes, got {chunk_size}")
        if max_file_duration is not None and max_file_duration <= 0:
            raise BagError(f"max_file_duration must be > 0 s (or None), got {max_file_duration}")
        if max_file_size is not None and max_file_size <= 1024:
            raise BagError(f"max_file_size must be > 1024 bytes (or None), got {max_file_size}")
        self._compression = _compression(compression)
        self._chunk_size = int(chunk_size)
        self._max_duration_ns = None if max_file_duration is None else int(max_file_duration * 1e9)
        self._max_size = max_file_size
        self._splits = max_file_duration is not None or max_file_size is not None
        self._fast = fast_messages
        self.custom_data: dict[str, str] = dict(custom_data or {})
        self.ros_distro = ros_distro
        self._topics: list[_Topic] = []
        self._file_records: list[tuple[str, dict[str, str]]] = []
        self._files: list[FileInfo] = []
        self._current: _OpenFile | None = None
        self._closed = False
        self.failure: BagWriteError | None = None
        self.path.mkdir(parents=True, exist_ok=True)
        self._reserve = self.path / RESERVE_FILE if reserve > 0 else None
        try:
            if self._reserve is not None:
                with open(self._reserve, "wb") as stream:
                    stream.write(b"\0" * reserve)
                    stream.flush()
                    os.fsync(stream.fileno())
            self._open_file()
        except OSError as error:
            self._release_reserve()
            raise BagWriteError(
                f"bag {self.path} cannot be created: {error.strerror or error}", error.errno
            ) from None

    # -- topics and metadata ------------------------------------------------
    def add_topic(
        self,
        name: str,
        type_name: str,
        *,
        offered_qos_profiles: Iterable[object] = (),
        type_hash: str | None = None,
        definition: str | None = None,
        serialization_format: str = "cdr",
    ) -> int:
        """Register a topic; returns its id for :meth:`write`.

        Args:
            name: topic name (``/tirebench/plant_state``).
            type_name: ``pkg/msg/Type``.
            offered_qos_profiles: the publishers' QoS (rclpy profiles or mappings).
            type_hash: RIHS01 hash; default: from the installed type's description.
            definition: ``ros2msg`` schema text; default: built from the installed ``.msg`` files.
        """
        self._check_open()
        self._check_writable()
        type_name = normalize_type_name(type_name)
        if any(t.info.name == name for t in self._topics):
            raise BagError(f"topic {name} is already in the bag")
        profiles = [qos_to_dict(p) for p in offered_qos_profiles]
        topic = _Topic(
            info=TopicInfo(
                name=name,
                type=type_name,
                serialization_format=serialization_format,
                offered_qos_profiles=profiles,
                type_description_hash=type_description_hash(type_name)
                if type_hash is None
                else type_hash,
            ),
            definition=full_definition_text(type_name) if definition is None else definition,
            qos_text=dump_qos_profiles(profiles),
        )
        self._topics.append(topic)
        topic_id = len(self._topics) - 1
        assert self._current is not None
        try:
            self._register(self._current, topic_id)
        except OSError as error:
            raise self._failed(error) from None
        return topic_id

    def topic_id(self, name: str) -> int:
        for index, topic in enumerate(self._topics):
            if topic.info.name == name:
                return index
        raise KeyError(name)

    # -- write failures ------------------------------------------------------
    def _release_reserve(self) -> None:
        if self._reserve is not None:
            try:
                self._reserve.unlink()
            except OSError:
                pass
            self._reserve = None

    def _failed(self, error: OSError) -> BagWriteError:
        """Note a failed write: the file keeps its complete records, the reserve is given back."""
        current = self._current
        name = current.path.name if current is not None else self.path.name
        kept = current.stream.tell() if current is not None else 0
        cause = (
            "disk full (ENOSPC)"
            if error.errno == errno_codes.ENOSPC
            else f"{errno_codes.errorcode.get(error.errno or 0, 'error')}: "
            f"{error.strerror or error}"
        )
        self.failure = BagWriteError(
            f"bag {self.path}: {cause} writing {name}; the bag keeps the {kept} bytes written "
            "before "
            "(its complete chunks), later messages are not recorded; complete it with: tirebench "
            "recover "
            f"{self.path}",
            error.errno,
        )
        self._release_reserve()
        if current is not None:
            current.stream.close()
            self._files.append(self._file_info(current))
            self._current = None
        return self.failure

    def _check_writable(self) -> None:
        if self.failure is not None:
            raise self.failure

    def add_file_metadata(self, name: str, record: Mapping[str, str]) -> None:
        """An MCAP metadata record written now and at the start of every later file.

        tirebench's own records (names ``tirebench*``) are sealed: their last entry,
        ``record_crc32``, is the CRC-32 of the whole record encoding before it
        (:func:`.mcap_format.sealed_entries`).  No chunk CRC covers metadata records, and a file
        cut short has no data-section CRC, so this is what lets a reader trust them.
        """
        self._check_open()
        self._check_writable()
        entry = (
            name,
            sealed_entries(name, record)
            if is_ours(name)
            else {str(k): str(v) for k, v in record.items()},
        )
        self._file_records.append(entry)
        assert self._current is not None
        try:
            self._current.writer.add_metadata(*entry)
        except OSError as error:
            raise self._failed(error) from None

    def set_custom_data(self, key: str, value: str) -> None:
        """A ``metadata.yaml`` custom_data entry (also in each file's ``rosbag2`` record)."""
        self.custom_data[str(key)] = str(value)

    # -- messages -----------------------------------------------------------
    def write(
        self,
        topic_id: int,
        data: bytes | memoryview,
        log_time: int,
        publish_time: int | None = None,
        sequence: int = 0,
    ) -> None:
        """Append one serialized message (times in ns since the epoch).

        Raises:
            BagWriteError: the file cannot be written (see the class docstring).
        """
        current = self._current
        if current is None:
            self._check_writable()
            raise BagError(f"bag {self.path} is closed")
        try:
            if (
                self._splits
                and current.first_time is not None
                and (
                    (
                        self._max_duration_ns is not None
                        and log_time - current.first_time >= self._max_duration_ns
                    )
                    or (
                        self._max_size is not None
                        and current.stream.tell() + current.writer.pending_bytes >= self._max_size
                    )
                )
            ):
                self._split()
                current = self._current
                assert current is not None
            current.writer.add_message(
                current.channels[topic_id],
                log_time,
                data,
                log_time if publish_time is None else publish_time,
                sequence,
            )
        except OSError as error:
            raise self._failed(error) from None
        if current.first_time is None or log_time < current.first_time:
            current.first_time = log_time
        if current.last_time is None or log_time > current.last_time:
            current.last_time = log_time
        current.message_count += 1
        self._topics[topic_id].info.message_count += 1

    def flush(self) -> None:
        """Close the chunk being filled and hand it to the OS (a crash loses nothing before
        this)."""
        if self._current is not None:
            try:
                self._current.writer.flush()
            except OSError as error:
                raise self._failed(error) from None

    # -- state --------------------------------------------------------------
    @property
    def message_count(self) -> int:
        return sum(t.info.message_count for t in self._topics)

    @property
    def file_paths(self) -> list[Path]:
        paths = [self.path / f.path for f in self._files]
        if self._current is not None:
            paths.append(self._current.path)
        return paths

    def info(self) -> BagInfo:
        """The metadata as of now (what ``metadata.yaml`` would say if closed now)."""
        files = list(self._files)
        if self._current is not None:
            files.append(self._file_info(self._current))
        starts = [f.starting_time_ns for f in files if f.message_count]
        ends = [f.starting_time_ns + f.duration_ns for f in files if f.message_count]
        start = min(starts) if starts else 0
        return BagInfo(
            topics=[TopicInfo(**vars(t.info)) for t in self._topics],
            files=files,
            starting_time_ns=start,
            duration_ns=(max(ends) - start) if ends else 0,
            message_count=self.message_count,
            custom_data=dict(self.custom_data),
            ros_distro=self.ros_distro,
        )

    def close(self) -> BagInfo:
        """Finish the current file and write ``metadata.yaml``; returns the metadata."""
        if self._closed:
            return (
                BagInfo.read(self.path) if (self.path / "metadata.yaml").exists() else self.info()
            )
        if self._current is not None:
            try:
                self._finish_file(self._current)
                self._current = None
            except OSError as error:
                self._failed(error)
        self._closed = True
        self._release_reserve()
        info = self.info()
        if self.failure is not None:
            info.custom_data["tirebench.write_error"] = str(self.failure)
            try:
                info.write(self.path)
            except OSError:
                (self.path / "metadata.yaml.tmp").unlink(missing_ok=True)
            return info
        info.write(self.path)
        return info

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- files --------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag {self.path} is closed")

    def _open_file(self) -> None:
        index = len(self._files)
        path = self.path / f"{self.path.name}_{index}.mcap"
        stream = UnbufferedFile(path)
        # Data-section CRC on: it is the only checksum over the records outside chunks.
        writer = FastMessageWriter(
            stream,
            chunk_size=self._chunk_size,
            compression=self._compression,
            fast=self._fast,
            enable_data_crcs=True,
        )
        writer.start(profile="ros2", library=LIBRARY)
        current = _OpenFile(path=path, stream=stream, writer=writer)
        for name, record in self._file_records:
            writer.add_metadata(name, record)
        for topic_id in range(len(self._topics)):
            self._register(current, topic_id)
        self._current = current

    def _register(self, current: _OpenFile, topic_id: int) -> None:
        topic = self._topics[topic_id]
        schema = current.schemas.get(topic.info.type)
        if schema is None:
            schema = current.writer.register_schema(
                topic.info.type, "ros2msg", topic.definition.encode()
            )
            current.schemas[topic.info.type] = schema
        current.channels[topic_id] = current.writer.register_channel(
            topic.info.name,
            topic.info.serialization_format,
            schema,
            {
                "offered_qos_profiles": topic.qos_text,
                "topic_type_hash": topic.info.type_description_hash,
            },
        )

    @staticmethod
    def _file_info(current: _OpenFile) -> FileInfo:
        start = current.first_time or 0
        duration = (current.last_time - start) if current.last_time is not None else 0
        return FileInfo(current.path.name, start, duration, current.message_count)

    def _finish_file(self, current: _OpenFile) -> None:
        metadata = self.info()  # includes this file, still current
        self._files.append(self._file_info(current))
        current.writer.add_metadata("rosbag2", {"serialized_metadata": metadata.serialized()})
        current.writer.finish()
        current.stream.sync()
        current.stream.close()

    def _split(self) -> None:
        assert self._current is not None
        self._finish_file(self._current)
        self._current = None
        self._open_file()
