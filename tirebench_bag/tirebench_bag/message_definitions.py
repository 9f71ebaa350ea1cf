"""ROS 2 ``.msg`` definitions: the schema text rosbag2 stores, and a parsed form.

rosbag2's MCAP storage stores, per message type, one schema of encoding
``ros2msg`` whose data is the type's ``.msg`` text followed by the text of
every type it depends on, each introduced by a delimiter line of 80 ``=``
and ``MSG: <package>/<Type>`` (rosbag2_storage_mcap,
``message_definition_cache.cpp``).  :func:`full_definition_text` builds that
text the same way — dependencies found with rosbag2's regular expression,
visited depth first in sorted order, each once — from the ``.msg`` files the
installed interface packages ship in ``share/<package>/msg/``.

:func:`parse_schema` turns such a text (ours, rosbag2's or ``rosbags``') back
into :class:`MessageDefinition`\\ s for the CDR decoder; the ``.msg`` syntax
itself is parsed by ``rosbags.typesys`` (:func:`schema_types`), and
:func:`message_typestore` gives the same types as a ``rosbags`` typestore.

No rclpy here: reading bags must work without a ROS graph.
"""

from __future__ import annotations

import functools
import importlib
import json
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore

if TYPE_CHECKING:
    from rosbags.interfaces.typing import BaseDesc, FieldDesc, NameDesc, Typesdict
    from rosbags.typesys.store import Typestore

PRIMITIVE_TYPES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    }
)
DELIMITER = "=" * 80 + "\n"

# rosbag2_storage_mcap's patterns (message_definition_cache.cpp), kept identical
# so that the dependency set and its order match what rosbag2 writes.
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PACKAGE_TYPENAME = re.compile(r"^([a-zA-Z][a-zA-Z0-9_]*)/((?:msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$")
_SCHEMA_SECTION = re.compile(r"^={80}\nMSG: (\S+)\n", re.MULTILINE)


class DefinitionNotFound(LookupError):
    """No installed ``.msg`` file for a type."""


def normalize_type_name(name: str, package: str | None = None) -> str:
    """``pkg/Type``, ``pkg/msg/Type`` or ``Type`` (in ``package``) → ``pkg/msg/Type``.

    Raises:
        ValueError: the name is not a ROS message type name.
    """
    if "/" not in name:
        if name == "Header":  # ROS 1 spelling some tools still write
            return "std_msgs/msg/Header"
        if package is None:
            raise ValueError(f"type {name!r} has no package and no package context was given")
        return f"{package}/msg/{name}"
    match = _PACKAGE_TYPENAME.match(name)
    if match is None:
        raise ValueError(f"{name!r} is not a message type name (expected pkg/msg/Type or pkg/Type)")
    return f"{match.group(1)}/{(match.group(2) or 'msg/').rstrip('/')}/{match.group(3)}"


def message_class(type_name: str) -> Any:  # Any: rosidl's generated classes have no types at all
    """The generated Python class of a message type (``pkg/msg/Type`` or ``pkg/Type``).

    Raises:
        ValueError: not a type name.
        ImportError, AttributeError: the type's package or class is not installed.
    """
    package, namespace, name = normalize_type_name(type_name).split("/")
    return getattr(importlib.import_module(f"{package}.{namespace}"), name)


def share_directories() -> list[Path]:
    """``<prefix>/share`` for every prefix of AMENT_PREFIX_PATH, then this interpreter's."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    seen: list[Path] = []
    for prefix in prefixes:
        share = Path(prefix) / "share"
        if share not in seen:
            seen.append(share)
    return seen


def _interface_file(type_name: str, suffix: str) -> Path:
    package, namespace, name = normalize_type_name(type_name).split("/")
    for share in share_directories():
        path = share / package / namespace / f"{name}{suffix}"
        if path.is_file():
            return path
    raise DefinitionNotFound(
        f"no {name}{suffix} for {type_name} in any share/{package}/{namespace}/ "
        f"(searched {', '.join(str(s) for s in share_directories())})"
    )


def message_text(type_name: str) -> str:
    """The installed ``.msg`` text of one type."""
    return _interface_file(type_name, ".msg").read_text()


def msg_dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types named in a ``.msg`` text, as rosbag2 finds them (sorted)."""
    found: set[str] = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        type_name = match.group(1)
        if type_name in PRIMITIVE_TYPES:
            continue
        found.add(type_name if "/" in type_name else f"{package}/{type_name}")
    return sorted(found)


def full_definition_text(type_name: str) -> str:
    """The ``ros2msg`` schema text rosbag2 writes for ``type_name`` (with dependencies).

    Raises:
        DefinitionNotFound: the type or one of its dependencies is not installed.
    """
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise RecursionError(f"definition of {type_name} nests deeper than 50 levels")
        package = normalize_type_name(name).split("/")[0]
        text = message_text(name)
        result = text
        for dependency in msg_dependencies(text, package):
            if dependency not in seen:
                seen.add(dependency)
                result += "\n" + DELIMITER + f"MSG: {dependency}\n" + append(dependency, depth - 1)
        return result

    return append(type_name, 50)


def type_description_hash(type_name: str) -> str:
    """The RIHS01 type hash of an installed type (from its ``share/.../<Type>.json``), or ''."""
    try:
        path = _interface_file(type_name, ".json")
    except DefinitionNotFound:
        return ""
    wanted = normalize_type_name(type_name)
    for entry in json.loads(path.read_text()).get("type_hashes", []):
        if entry.get("type_name") == wanted:
            return str(entry.get("hash_string", ""))
    return ""


@dataclass(frozen=True)
class MessageField:
    """One field of a message definition.

    Attributes:
        name: field name.
        type_name: a primitive name (``float64``, ``string``, ...) or a
            normalized message type ``pkg/msg/Type``.
        array: ``None`` (a single value), ``"fixed"`` (``T[N]``) or
            ``"sequence"`` (``T[]`` or ``T[<=N]``).
        length: N of a fixed array, the bound of a bounded sequence, else 0.
    """

    name: str
    type_name: str
    array: str | None = None
    length: int = 0

    @property
    def is_primitive(self) -> bool:
        return self.type_name in PRIMITIVE_TYPES


@dataclass(frozen=True)
class MessageDefinition:
    """The fields (constants left out) of one message type."""

    type_name: str
    fields: tuple[MessageField, ...]


def _field(name: str, description: FieldDesc) -> MessageField:
    """One field of a rosbags field description: (``Nodetype``, payload)."""
    kind, payload = description
    if isinstance(payload, str):  # NAME: a message type
        return MessageField(name, normalize_type_name(payload))
    first, length = payload
    if isinstance(first, str):  # BASE: (primitive, string bound); bounded strings read as strings
        return MessageField(name, first)
    # ARRAY or SEQUENCE: (element, N); a sequence's N is its bound (0: unbounded)
    array = "fixed" if kind == Nodetype.ARRAY else "sequence"
    return MessageField(name, _element_type(first), array, int(length))


def _element_type(element: BaseDesc | NameDesc) -> str:
    _kind, payload = element
    return normalize_type_name(payload) if isinstance(payload, str) else payload[0]


def split_schema(root_type: str, text: str) -> dict[str, str]:
    """Per-type ``.msg`` texts of a ``ros2msg`` schema (root first)."""
    sections: dict[str, str] = {}
    matches = list(_SCHEMA_SECTION.finditer(text))
    root_end = matches[0].start() if matches else len(text)
    sections[normalize_type_name(root_type)] = text[:root_end]
    for index, match in enumerate(matches):
        end = matches[index + 1].start() if index + 1 < len(matches) else len(text)
        sections.setdefault(normalize_type_name(match.group(1)), text[match.end() : end])
    return sections


def schema_types(root_type: str, text: str) -> Typesdict:
    """The rosbags type descriptions of every type in a ``ros2msg`` schema text.

    What :func:`parse_schema` reads and what a ``rosbags`` typestore registers
    (:func:`message_typestore`).  Each section is parsed on its own, the first
    one of a type kept (as the hand-written parser it replaced did).

    Raises:
        ValueError: a section does not parse as a ``.msg`` text.
    """
    return dict(_schema_types(root_type, text))


@functools.lru_cache(maxsize=256)
def _schema_types(root_type: str, text: str) -> Typesdict:
    # rosbags' PEG parser takes tens of milliseconds for PlantState's schema
    # (the hand-written parser it replaced, a fraction of one); every channel,
    # file and field reader of a run parses the same few schemas, so each text
    # is parsed once.  Callers get a copy of the mapping; its values are tuples.
    types: Typesdict = {}
    for name, section in split_schema(root_type, text).items():
        try:
            parsed = get_types_from_msg(section, name)
        except TypesysError as error:
            raise ValueError(
                f"schema of {root_type}: section {name} is not .msg text "
                f"(rosbags: {' '.join(str(error).split())})"
            ) from error
        types.setdefault(name, parsed[name])
    return types


def message_typestore(root_type: str, text: str) -> Typestore:
    """A ``rosbags`` typestore holding every type of a ``ros2msg`` schema (to serialize with).

    Raises:
        ValueError: the text does not parse.
    """
    store = get_typestore(Stores.EMPTY)
    store.register(schema_types(root_type, text))
    return store


def parse_schema(root_type: str, text: str) -> dict[str, MessageDefinition]:
    """All definitions in a ``ros2msg`` schema text, by normalized type name.

    The ``.msg`` syntax is parsed by ``rosbags.typesys`` (constants, bounds,
    comments, ``Header``); this keeps the fields in the form the CDR decoder
    walks.

    Raises:
        ValueError: the text does not parse, or a referenced type has no section.
    """
    definitions = {
        name: MessageDefinition(name, tuple(_field(f, d) for f, d in fields))
        for name, (_constants, fields) in schema_types(root_type, text).items()
    }
    for definition in list(definitions.values()):
        for field in definition.fields:
            if not field.is_primitive and field.type_name not in definitions:
                if field.type_name in BUILTIN_DEFINITIONS:
                    definitions[field.type_name] = BUILTIN_DEFINITIONS[field.type_name]
                    continue
                raise ValueError(
                    f"schema of {root_type} uses {field.type_name} (field {definition.type_name}."
                    f"{field.name}) but has no definition for it"
                )
    return definitions


# Types so basic that a writer may leave them out of a schema.
BUILTIN_DEFINITIONS: dict[str, MessageDefinition] = {
    "builtin_interfaces/msg/Time": MessageDefinition(
        "builtin_interfaces/msg/Time",
        (MessageField("sec", "int32"), MessageField("nanosec", "uint32")),
    ),
    "builtin_interfaces/msg/Duration": MessageDefinition(
        "builtin_interfaces/msg/Duration",
        (MessageField("sec", "int32"), MessageField("nanosec", "uint32")),
    ),
}
