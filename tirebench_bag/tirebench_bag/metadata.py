"""``metadata.yaml`` of a rosbag2 bag directory, version 9 (ROS 2 Jazzy).

The layout follows rosbag2_storage's YAML encoder (``yaml.hpp``): top key
``rosbag2_bagfile_information`` with ``version``, ``storage_identifier``,
``duration.nanoseconds``, ``starting_time.nanoseconds_since_epoch``,
``message_count``, ``topics_with_message_count`` (each a ``topic_metadata``
— ``name``, ``type``, ``serialization_format``, ``offered_qos_profiles`` as a
YAML sequence since version 9, ``type_description_hash`` — and its
``message_count``), ``compression_format``, ``compression_mode``,
``relative_file_paths``, ``files`` (``path``, ``starting_time``,
``duration``, ``message_count``), ``custom_data`` (string → string) and
``ros_distro``.  rosbag2 writes this file only when a bag is closed; the same
document, without the top key, goes into each MCAP file's ``rosbag2``
metadata record under ``serialized_metadata``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .qos import QosProfileRecord, parse_qos_profiles
from .yaml_document import YamlMapping

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
TOP_KEY = "rosbag2_bagfile_information"


@dataclass
class TopicInfo:
    """One topic of a bag (``topics_with_message_count`` entry)."""

    name: str
    type: str
    serialization_format: str = "cdr"
    offered_qos_profiles: list[QosProfileRecord] = field(default_factory=list)
    type_description_hash: str = ""
    message_count: int = 0

    def to_yaml(self) -> dict[str, object]:
        return {
            "topic_metadata": {
                "name": self.name,
                "type": self.type,
                "serialization_format": self.serialization_format,
                "offered_qos_profiles": list(self.offered_qos_profiles),
                "type_description_hash": self.type_description_hash,
            },
            "message_count": self.message_count,
        }


@dataclass
class FileInfo:
    """One storage file of a bag (``files`` entry)."""

    path: str
    starting_time_ns: int = 0
    duration_ns: int = 0
    message_count: int = 0

    def to_yaml(self) -> dict[str, object]:
        return {
            "path": self.path,
            "starting_time": {"nanoseconds_since_epoch": self.starting_time_ns},
            "duration": {"nanoseconds": self.duration_ns},
            "message_count": self.message_count,
        }


@dataclass
class BagInfo:
    """The content of ``metadata.yaml``."""

    topics: list[TopicInfo] = field(default_factory=list)
    files: list[FileInfo] = field(default_factory=list)
    starting_time_ns: int = 0
    duration_ns: int = 0
    message_count: int = 0
    storage_identifier: str = "mcap"
    compression_format: str = ""
    compression_mode: str = ""
    custom_data: dict[str, str] = field(default_factory=dict)
    ros_distro: str = "jazzy"
    version: int = METADATA_VERSION

    @property
    def relative_file_paths(self) -> list[str]:
        return [f.path for f in self.files]

    def to_yaml(self) -> dict[str, object]:
        """The document under ``rosbag2_bagfile_information`` (field order as rosbag2's).

        Always version 9: the QoS profiles are written in version 9's form,
        whatever version the document was read from.
        """
        return {
            "version": METADATA_VERSION,
            "storage_identifier": self.storage_identifier,
            "duration": {"nanoseconds": self.duration_ns},
            "starting_time": {"nanoseconds_since_epoch": self.starting_time_ns},
            "message_count": self.message_count,
            "topics_with_message_count": [t.to_yaml() for t in self.topics],
            "compression_format": self.compression_format,
            "compression_mode": self.compression_mode,
            "relative_file_paths": self.relative_file_paths,
            "files": [f.to_yaml() for f in self.files],
            "custom_data": {str(k): str(v) for k, v in self.custom_data.items()},
            "ros_distro": self.ros_distro,
        }

    def serialized(self) -> str:
        """The YAML text of :meth:`to_yaml` (the MCAP ``rosbag2`` record's
        ``serialized_metadata``)."""
        return yaml.safe_dump(
            self.to_yaml(), sort_keys=False, default_flow_style=False, allow_unicode=True
        )

    def write(self, directory: Path) -> Path:
        """Write ``directory/metadata.yaml`` atomically (a reader never sees half a file)."""
        path = Path(directory) / METADATA_FILE
        temporary = path.with_name(METADATA_FILE + ".tmp")
        text = yaml.safe_dump(
            {TOP_KEY: self.to_yaml()}, sort_keys=False, default_flow_style=False, allow_unicode=True
        )
        with open(temporary, "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
        return path

    @classmethod
    def from_yaml(cls, document: YamlMapping) -> BagInfo:
        """Parse a ``rosbag2_bagfile_information`` document (versions 5–9)."""
        version = int(document["version"])
        topics = []
        for entry in document.get("topics_with_message_count") or []:
            meta = entry["topic_metadata"]
            topics.append(
                TopicInfo(
                    name=meta["name"],
                    type=meta["type"],
                    serialization_format=meta.get("serialization_format", "cdr"),
                    offered_qos_profiles=parse_qos_profiles(meta.get("offered_qos_profiles")),
                    type_description_hash=meta.get("type_description_hash", "") or "",
                    message_count=int(entry.get("message_count", 0)),
                )
            )
        files = [
            FileInfo(
                path=f["path"],
                starting_time_ns=int(f["starting_time"]["nanoseconds_since_epoch"]),
                duration_ns=int(f["duration"]["nanoseconds"]),
                message_count=int(f["message_count"]),
            )
            for f in document.get("files") or []
        ]
        if not files:
            files = [FileInfo(path=p) for p in document.get("relative_file_paths") or []]
        return cls(
            topics=topics,
            files=files,
            starting_time_ns=int(document["starting_time"]["nanoseconds_since_epoch"]),
            duration_ns=int(document["duration"]["nanoseconds"]),
            message_count=int(document["message_count"]),
            storage_identifier=document.get("storage_identifier", ""),
            compression_format=document.get("compression_format", "") or "",
            compression_mode=document.get("compression_mode", "") or "",
            custom_data={str(k): str(v) for k, v in (document.get("custom_data") or {}).items()},
            ros_distro=document.get("ros_distro", "") or "",
            version=version,
        )

    @classmethod
    def read(cls, directory: Path) -> BagInfo:
        """Read ``directory/metadata.yaml``.

        Raises:
            FileNotFoundError: the bag has no metadata.yaml (not closed cleanly).
            ValueError: the file is not a rosbag2 metadata document.
        """
        path = Path(directory) / METADATA_FILE
        document = yaml.safe_load(path.read_text(encoding="utf-8"))
        if not isinstance(document, dict) or TOP_KEY not in document:
            raise ValueError(f"{path} has no {TOP_KEY!r} document")
        return cls.from_yaml(document[TOP_KEY])
