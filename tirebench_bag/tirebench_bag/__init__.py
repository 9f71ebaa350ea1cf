"""tirebench_bag: bags in rosbag2 layout with MCAP storage, without rclpy.

Writing, reading, loading as numpy arrays, recovery and the run records a
tirebench bag carries.  Nothing here imports rclpy or another tirebench
package (a message class is looked up by name only when asked for:
:func:`message_class`): bags are read and written without a ROS graph (the
ROS side — recorder, replay, live view — lives in tirebench_bringup and uses
this package).  The public API is what :data:`__all__` lists; the modules behind it:

- :mod:`.writer` — :class:`BagWriter`, the rosbag2-layout MCAP writer, over
  :mod:`.mcap_writer` (the ``mcap`` library's Writer, unbuffered and fast per message, its
  chunks self-describing: :mod:`.chunk_definitions`).
- :mod:`.loader` — :func:`load_bag` (a bag as numpy arrays per topic and field:
  :mod:`.decoding`), and through :mod:`.raw_messages` :func:`read_raw` (every
  message's bytes, for replay and recovery); the files of a bag are found by
  :mod:`.storage` and read together by :mod:`.mcap_files` (SQLite bags:
  :mod:`.sqlite_storage`).
- :mod:`.recovery` — :func:`recover_bag`: rewrite a cut-short bag as a complete one, read
  back and compared before it is reported or put in place (:mod:`.recovery_check`), written
  aside and moved in whole, nothing left behind by a kill (:mod:`.staging`,
  :mod:`.staging_guard`).
- :mod:`.run_metadata` — the run record (:class:`RunMetadata`), the recorder's
  reception counts (:class:`ReceptionCounts`), their ``metadata.yaml`` form.
- :mod:`.verdict_record` — the run verdict a bag carries (:class:`Verdict`,
  :class:`RunEvent`, the causes in :data:`POLICY`, the record :data:`VERDICT_RECORD`).
- :mod:`.message_definitions` — the ``ros2msg`` schema text rosbag2 writes
  (:func:`full_definition_text`), parsed through ``rosbags.typesys``
  (:func:`parse_schema`, :func:`message_typestore`).
- :mod:`.cdr` — bulk CDR decoding of fixed-layout messages (:func:`probe_layout`,
  :class:`FieldReader`).
- :mod:`.metadata` — ``metadata.yaml`` (version 9); :mod:`.qos` — QoS profiles
  as rosbag2 stores them; :mod:`.reader` — record-by-record, streaming MCAP
  reading that survives truncation and damage (:mod:`.mcap_format`,
  :mod:`.file_source`, :mod:`.summary`, :mod:`.walk`, :mod:`.record_scanner`,
  :mod:`.resync`, :mod:`.walk_findings`, :mod:`.compression`, what it holds:
  :mod:`.file_scan`); :mod:`.damage` and :mod:`.errors` — what goes wrong.

See ``docs/recording.md`` for the layout and how conformance is checked.
"""

from __future__ import annotations

from .cdr import CdrLayout, FieldReader, UnsupportedLayout, decode_messages, probe_layout
from .damage import Damage
from .decoding import TopicData
from .errors import (
    BagError,
    DamagedBagError,
    DamagedBagWarning,
    MissingTopicError,
    MixedRunsError,
    TruncatedBagWarning,
)
from .loader import Bag, load_bag
from .message_definitions import (
    DefinitionNotFound,
    MessageDefinition,
    MessageField,
    full_definition_text,
    message_class,
    message_text,
    message_typestore,
    normalize_type_name,
    parse_schema,
)
from .metadata import BagInfo, FileInfo, TopicInfo
from .qos import parse_qos_profiles, qos_profile_kwargs
from .raw_messages import RawBag, RawMessage, read_raw
from .recovery import RecoveryResult, recover_bag
from .run_metadata import (
    RUN_RECORD,
    ReceptionCounts,
    RunMetadata,
    TopicCounts,
    parse_notes,
    software_version,
    step_reader,
    to_custom_data,
)
from .verdict_record import (
    DEFAULT_MAX_SHARE,
    POLICY,
    VERDICT_CUSTOM_PREFIX,
    VERDICT_RECORD,
    Rule,
    RunEvent,
    Verdict,
)
from .writer import COMPRESSIONS, BagWriteError, BagWriter

__all__ = [
    # writing
    "BagWriter",
    "BagWriteError",
    "COMPRESSIONS",
    # reading and loading
    "Bag",
    "RawBag",
    "RawMessage",
    "TopicData",
    "BagInfo",
    "FileInfo",
    "TopicInfo",
    "Damage",
    "load_bag",
    "read_raw",
    # recovery
    "RecoveryResult",
    "recover_bag",
    # run records
    "RUN_RECORD",
    "RunMetadata",
    "ReceptionCounts",
    "TopicCounts",
    "parse_notes",
    "software_version",
    "step_reader",
    "to_custom_data",
    # the run verdict
    "DEFAULT_MAX_SHARE",
    "POLICY",
    "Rule",
    "RunEvent",
    "VERDICT_CUSTOM_PREFIX",
    "VERDICT_RECORD",
    "Verdict",
    # message definitions and CDR
    "CdrLayout",
    "DefinitionNotFound",
    "FieldReader",
    "MessageDefinition",
    "MessageField",
    "UnsupportedLayout",
    "decode_messages",
    "full_definition_text",
    "message_class",
    "message_text",
    "message_typestore",
    "normalize_type_name",
    "parse_schema",
    "probe_layout",
    # QoS as stored
    "parse_qos_profiles",
    "qos_profile_kwargs",
    # errors
    "BagError",
    "DamagedBagError",
    "DamagedBagWarning",
    "MissingTopicError",
    "MixedRunsError",
    "TruncatedBagWarning",
]
