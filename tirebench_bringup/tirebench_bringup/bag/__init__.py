"""Bags in rosbag2 layout with MCAP storage: writing, reading, bulk decoding, recovery.

Modules (none imports rclpy):

- :mod:`.writer` — :class:`BagWriter`, the rosbag2-layout MCAP writer.
- :mod:`.metadata` — ``metadata.yaml`` (version 9).
- :mod:`.qos` — QoS profiles as rosbag2 stores them.
- :mod:`.message_definitions` — ``ros2msg`` schema text with dependencies; parsing.
- :mod:`.cdr` — bulk CDR decoding of fixed-layout messages into numpy arrays.
- :mod:`.reader` — record-by-record MCAP reading that survives truncation.
- :mod:`.loader` — :func:`load_bag`: a bag as numpy arrays per topic and field.
- :mod:`.run_metadata` — run metadata and reception counts stored in a bag.
- :mod:`.recovery` — :func:`recover_bag`: rewrite a cut-short bag as a complete one.

See ``docs/recording.md`` for the layout and how conformance is checked.
"""

from __future__ import annotations

from .errors import (
    BagError,
    DamagedBagError,
    DamagedBagWarning,
    MissingTopicError,
    MixedRunsError,
    TruncatedBagWarning,
)
from .loader import Bag, RawBag, TopicData, load_bag, read_raw
from .metadata import BagInfo, FileInfo, TopicInfo
from .reader import Damage
from .recovery import RecoveryResult, recover_bag
from .run_metadata import ReceptionCounts, RunMetadata, TopicCounts
from .writer import BagWriter

__all__ = [
    "Bag",
    "BagError",
    "BagInfo",
    "BagWriter",
    "Damage",
    "DamagedBagError",
    "DamagedBagWarning",
    "FileInfo",
    "MissingTopicError",
    "MixedRunsError",
    "RawBag",
    "ReceptionCounts",
    "RecoveryResult",
    "RunMetadata",
    "TopicCounts",
    "TopicData",
    "TopicInfo",
    "TruncatedBagWarning",
    "load_bag",
    "read_raw",
    "recover_bag",
]
