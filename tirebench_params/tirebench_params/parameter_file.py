"""The one reader of ROS 2 parameter files, and the one parser of parameter values.

Every entry point of the project — the nodes (before ``rclpy.init``), ``tirebench
launch`` (its ``--params`` file and its ``--set`` values), ``check``, ``simulate``,
the recorder, analysis and identification — reads a parameter file through
:func:`read_parameter_file` and a single value through :func:`parse_value`, so a
file means the same to all of them and to rcl, which gives the nodes their values.

How a value is read (decided once, for every reader): **the rcl rules**, not
YAML 1.1's.  rcl's YAML parameter parser (``rcl_yaml_param_parser``, the code
behind ``--params-file`` and ``-p name:=value``) reads an unquoted scalar as

1. a bool if it is one of ``true True TRUE yes Yes YES on On ON y Y`` (or the
   ``false``/``no``/``off``/``n`` forms);
2. else an integer if C ``strtoll(value, 0)`` takes all of it (``42``,
   ``-7``, ``0x1F``; a leading ``0`` is octal);
3. else a double if C ``strtod`` takes all of it — so ``1e9``, ``5e-5``,
   ``.5``, ``inf`` and ``nan`` are numbers (YAML 1.1, and PyYAML, read ``1e9``
   as a *string*: that disagreement is why this module exists), and
   ``.inf``/``.nan`` too;
4. else a string.

A quoted scalar (``'1e9'``, ``"on"``) is always a string.  A YAML tag, an
anchor or a null (an empty value) is refused: rcl has no null parameter.

Every problem is a :class:`ParameterFileError`: one line naming the file, the
key (``/**.ros__parameters.supply_voltage``, or ``(file)`` / ``(top level)``
when the whole file is wrong) and what is wrong.  Never a traceback, never a
silent default: an empty file is an error, not "the default set".
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TypeAlias

import yaml

from tirebench_params.ranges import ParameterError

#: rcl's bool spellings (rcl_yaml_param_parser/src/parse.c, ``get_value``).
#: Parameters the ROS 2 runtime adds to every node; never part of a bench set.
ROS_BUILTIN_PARAMETERS = ("use_sim_time", "qos_overrides", "start_type_description_service")

TRUE_WORDS = frozenset({"Y", "y", "yes", "Yes", "YES", "true", "True", "TRUE", "on", "On", "ON"})
FALSE_WORDS = frozenset(
    {"N", "n", "no", "No", "NO", "false", "False", "FALSE", "off", "Off", "OFF"}
)
_SPECIAL_FLOATS = {
    ".nan": math.nan,
    ".NaN": math.nan,
    ".NAN": math.nan,
    ".inf": math.inf,
    ".Inf": math.inf,
    ".INF": math.inf,
    "-.inf": -math.inf,
    "-.Inf": -math.inf,
    "-.INF": -math.inf,
}
# What C's strtoll(value, &end, 0) consumes entirely: optional space and sign, then hex,
# octal (leading 0) or decimal digits.
_INTEGER = re.compile(r"[ \t\n\v\f\r]*([+-]?)(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)")
# What C's strtod consumes entirely (decimal and hex floats, inf/infinity/nan).
_DECIMAL_FLOAT = re.compile(r"[ \t\n\v\f\r]*[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_HEX_FLOAT = re.compile(
    r"[ \t\n\v\f\r]*[+-]?0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)"
    r"(?:[pP][+-]?[0-9]+)?"
)
_WORD_FLOAT = re.compile(r"[ \t\n\v\f\r]*[+-]?(?:inf|infinity|nan)", re.IGNORECASE)
_INT64 = (-(1 << 63), (1 << 63) - 1)

#: One rcl parameter value: a scalar, or a list of scalars (of one type: _leaf checks that).
Scalar: TypeAlias = bool | int | float | str
ParameterValue: TypeAlias = Scalar | list[Scalar]


class ParameterFileError(ParameterError):
    """A parameter file (or a ``name:=value``) that cannot be read.  ``str()`` is one line."""

    def __init__(self, path: str | Path, key: str, problem: str) -> None:
        self.path = str(path)
        self.key = key
        self.problem = problem
        super().__init__([f"{key}: {problem}"], self.path)

    def __str__(self) -> str:
        # One line whatever the input held: a key or value with a line break is shown quoted.
        parts = [self.path, self.key, self.problem]
        path, key, problem = (repr(p) if any(c in p for c in "\n\r") else p for p in parts)
        return f"parameter file {path}: {key}: {problem}"

    def one_line(self) -> str:
        return str(self)


def parse_value(text: str) -> Scalar:
    """One unquoted scalar read the way rcl reads it (module docstring, rules 1–4)."""
    if text in TRUE_WORDS:
        return True
    if text in FALSE_WORDS:
        return False
    match = _INTEGER.fullmatch(text)
    if match:
        sign, digits = match.groups()
        if digits.lower().startswith("0x"):
            value = int(digits, 16)
        elif len(digits) > 1 and digits.startswith("0"):
            value = int(digits, 8)
        else:
            value = int(digits)
        value = -value if sign == "-" else value
        if _INT64[0] <= value <= _INT64[1]:
            return value
        # strtoll overflows (ERANGE): rcl goes on to strtod, which takes it as a double.
    if text in _SPECIAL_FLOATS:
        return _SPECIAL_FLOATS[text]
    if _DECIMAL_FLOAT.fullmatch(text) or _WORD_FLOAT.fullmatch(text):
        number = float(text.strip())
        if math.isinf(number) and not _WORD_FLOAT.fullmatch(text):
            return text  # strtod's ERANGE (e.g. 1e999): rcl keeps the text as a string
        return number
    if _HEX_FLOAT.fullmatch(text):
        stripped = text.strip()
        return float.fromhex(stripped if "p" in stripped.lower() else stripped + "p0")
    return text


def parse_assignment(assignment: str, source: str = "--set") -> tuple[str, ParameterValue]:
    """``name:=value`` (a ``-p`` / ``--set`` argument) as rcl reads it: the value is YAML."""
    name, separator, text = assignment.partition(":=")
    if not separator or not name:
        raise ParameterFileError(source, assignment, "expected NAME:=VALUE")
    document = _load(text, source, name)
    if isinstance(document, Mapping):
        raise ParameterFileError(
            source, name, f"value {text!r} is a mapping; a parameter takes a single value or a list"
        )
    return name, _leaf(document, source, name)


# ---------------------------------------------------------------------------
# YAML with rcl's scalars


class _Scalar(str):
    """A scalar's text and whether it was quoted (quoted text is always a string)."""

    quoted: bool = False


class _RefusedYaml(yaml.YAMLError):
    """Valid YAML that a parameter file may not hold; read like PyYAML's own errors."""

    def __init__(self, problem: str, mark: object) -> None:
        super().__init__(problem)
        self.problem = problem
        self.problem_mark = mark


class _Loader(yaml.SafeLoader):
    """Safe YAML whose scalars stay text until :func:`parse_value` reads them.

    Stricter than YAML where rcl's parameter parser is: an alias (``*name``) is refused, as
    rcl refuses it (and a recursive one would otherwise recurse without end), and so is a key
    given twice in one mapping (YAML would keep the last silently)."""

    def compose_node(self, parent: yaml.Node | None, index: int) -> yaml.Node | None:
        if self.check_event(yaml.AliasEvent):
            # peek_event is untyped in types-PyYAML: looked up, it types as the event it returns.
            event: yaml.AliasEvent = getattr(self, "peek_event")()  # noqa: B009
            raise _RefusedYaml(
                f"alias *{event.anchor} is not supported (rcl's parameter parser refuses "
                "aliases): write the value out",
                event.start_mark,
            )
        return super().compose_node(parent, index)

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[object, object]:
        seen: dict[object, int] = {}
        for key_node, _value in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise _RefusedYaml(
                    f"key {str(key)!r} is given twice in one mapping (first on line "
                    f"{seen[key] + 1}): keep one",
                    key_node.start_mark,
                )
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


def _construct_scalar(loader: _Loader, node: yaml.ScalarNode) -> _Scalar | None:
    if node.tag not in ("tag:yaml.org,2002:str", "?") and not node.tag.startswith(
        "tag:yaml.org,2002:"
    ):
        raise yaml.constructor.ConstructorError(
            None, None, f"tag {node.tag} is not allowed", node.start_mark
        )
    if node.style is None and node.value in ("", "~", "null", "Null", "NULL"):
        return None
    scalar = _Scalar(node.value)
    scalar.quoted = node.style in ("'", '"', "|", ">")
    return scalar


# Every scalar, whatever YAML 1.1 would resolve it to, goes through one constructor.
_Loader.yaml_implicit_resolvers = {}
for _tag in (
    "tag:yaml.org,2002:str",
    "tag:yaml.org,2002:int",
    "tag:yaml.org,2002:float",
    "tag:yaml.org,2002:bool",
    "tag:yaml.org,2002:null",
    "tag:yaml.org,2002:timestamp",
):
    _Loader.add_constructor(_tag, _construct_scalar)


def _mark(error: yaml.YAMLError) -> str:
    mark = getattr(error, "problem_mark", None) or getattr(error, "context_mark", None)
    return f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "(file)"


# The document yaml.load gives, of whatever shape (types-PyYAML leaves it untyped): object, so
# that every caller checks its shape.
def _load(text: str, path: str | Path, key: str = "(file)") -> object:
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as error:
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        where = _mark(error) if key == "(file)" else key
        kind = "" if isinstance(error, _RefusedYaml) else "not valid YAML: "
        raise ParameterFileError(path, where, f"{kind}{problem}") from None


def load_yaml_text(text: str, source: str | Path) -> object:
    """A YAML document of whatever shape, with rcl's scalars (plain data: dicts, lists,
    values)."""
    return _plain(_load(text, source), source, "")


def _plain(value: object, path: str | Path, key: str) -> object:
    if isinstance(value, Mapping):
        return {str(k): _plain(v, path, f"{key}.{k}" if key else str(k)) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v, path, f"{key}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, _Scalar):
        return str(value) if value.quoted else parse_value(str(value))
    return value


def _leaf(value: object, path: str | Path, key: str) -> ParameterValue:
    """A parameter value: a scalar or a list of scalars of one type (rcl's arrays)."""
    if value is None:
        raise ParameterFileError(path, key, "no value (rcl has no null parameter)")
    if isinstance(value, _Scalar):
        return str(value) if value.quoted else parse_value(str(value))
    if isinstance(value, list):
        items: list[Scalar] = []
        for index, item in enumerate(value):
            if isinstance(item, (list, Mapping)) or item is None:
                raise ParameterFileError(
                    path, f"{key}[{index}]", "a list item must be a single value"
                )
            leaf = _leaf(item, path, key)
            assert not isinstance(leaf, list)  # an item is a single value (checked above)
            items.append(leaf)
        if not items:
            raise ParameterFileError(path, key, "an empty list has no type; leave the key out")
        kinds = {type(item) for item in items}
        if kinds == {int, float}:
            raise ParameterFileError(
                path,
                key,
                "a list mixes integers and doubles; write every item with a decimal point",
            )
        if len(kinds) > 1:
            raise ParameterFileError(
                path,
                key,
                "a list must hold values of one type, got "
                + ", ".join(sorted(k.__name__ for k in kinds)),
            )
        return items
    raise ParameterFileError(path, key, f"unexpected value {value!r}")


# ---------------------------------------------------------------------------
# parameter files


@dataclass(frozen=True)
class ParameterFile:
    """A read ROS 2 parameter file.

    Attributes:
        path: the file.
        nodes: node name (``/**``, ``plant``, ``/tirebench/plant``, ...) →
            flattened parameters (``"friction.model" -> value``), in file order.
    """

    path: Path
    nodes: dict[str, dict[str, ParameterValue]]

    def parameters(self) -> dict[str, ParameterValue]:
        """Every node entry's parameters merged (the bench sets have one entry, ``/**``)."""
        merged: dict[str, ParameterValue] = {}
        for values in self.nodes.values():
            merged.update(values)
        return merged

    def nested(self) -> dict[str, object]:
        """:meth:`parameters` as nested groups, as in the file."""
        return unflatten_mapping(self.parameters())


def _flatten(
    block: Mapping[str, object], path: Path, key: str, out: dict[str, ParameterValue], prefix: str
) -> None:
    for name, value in block.items():
        full = f"{prefix}{name}"
        where = f"{key}.{full}"
        if not isinstance(name, str) or not name:
            raise ParameterFileError(path, where, "a parameter name must be a non-empty text")
        if isinstance(value, Mapping):
            if not value:
                raise ParameterFileError(path, where, "an empty group has no parameters")
            _flatten(value, path, key, out, f"{full}.")
        else:
            out[full] = _leaf(value, path, where)


def _node_entries(
    document: Mapping[str, object],
    path: Path,
    prefix: str,
    nodes: dict[str, dict[str, ParameterValue]],
) -> None:
    for name, entry in document.items():
        key = f"{prefix}{name}"
        if not isinstance(entry, Mapping):
            raise ParameterFileError(
                path,
                key,
                "a node entry must map 'ros__parameters' to the node's parameters, "
                f"got {type(entry).__name__ if entry is not None else 'nothing'}",
            )
        if "ros__parameters" in entry:
            extra = sorted(str(k) for k in entry if k != "ros__parameters")
            if extra:
                raise ParameterFileError(
                    path, key, f"unknown entries {extra} next to 'ros__parameters'"
                )
            block = entry["ros__parameters"]
            where = f"{key}.ros__parameters"
            if not isinstance(block, Mapping):
                raise ParameterFileError(
                    path, where, "must be a mapping of parameter names to values"
                )
            values: dict[str, ParameterValue] = {}
            _flatten(block, path, where, values, "")
            nodes[key] = values
        elif entry and all(isinstance(v, Mapping) for v in entry.values()):
            _node_entries(
                entry, path, f"{key}/", nodes
            )  # a namespace level: ns: node: ros__parameters
        else:
            found = ", ".join(repr(str(k)) for k in entry) or "nothing"
            raise ParameterFileError(path, key, f"has no 'ros__parameters' (found {found})")


def read_parameter_file(path: str | Path) -> ParameterFile:
    """Read a ROS 2 parameter file as rcl reads it (module docstring).

    Raises:
        ParameterFileError: no such file, binary or not UTF-8, not YAML, empty,
            not a mapping of node entries, a node entry without
            ``ros__parameters``, a null, a nested list or a mixed list —
            naming the file and the key.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ParameterFileError(path, "(file)", "no such file") from None
    except IsADirectoryError:
        raise ParameterFileError(path, "(file)", "is a directory, not a parameter file") from None
    except OSError as error:
        raise ParameterFileError(path, "(file)", f"cannot be read: {error.strerror}") from None
    return read_parameter_data(data, path)


def read_parameter_data(data: bytes | str, path: str | Path) -> ParameterFile:
    """:func:`read_parameter_file` of a file's content (e.g. a set stored in a bag); ``path``
    names it in errors."""
    path = Path(path)
    if isinstance(data, str):
        data = data.encode("utf-8")
    if b"\0" in data:
        raise ParameterFileError(path, "(file)", "binary data (a NUL byte), not a YAML text")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ParameterFileError(path, "(file)", f"not UTF-8 text (byte {error.start})") from None
    document = _load(text, path)
    if document is None:
        raise ParameterFileError(
            path, "(file)", "empty: no node entry such as '/**: {ros__parameters: ...}'"
        )
    if not isinstance(document, Mapping):
        kind = "a list" if isinstance(document, list) else f"a single value {str(document)!r}"
        raise ParameterFileError(
            path,
            "(top level)",
            f"is {kind}; a parameter file maps node names (e.g. '/**') to 'ros__parameters'",
        )
    nodes: dict[str, dict[str, ParameterValue]] = {}
    _node_entries(document, path, "", nodes)
    return ParameterFile(path=path, nodes=nodes)


def bench_block(read: ParameterFile) -> dict[str, ParameterValue]:
    """The one node entry of a bench parameter set (``/**``, or its only entry)."""
    if len(read.nodes) > 1 and "/**" not in read.nodes:
        raise ParameterFileError(
            read.path,
            "(top level)",
            "a bench parameter set has one node entry "
            f"or '/**', found {', '.join(sorted(read.nodes))}",
        )
    return dict(read.nodes.get("/**", next(iter(read.nodes.values()))))


def _ros_args_values(argv: list[str], flags: tuple[str, ...]) -> list[str]:
    """The value after each of ``flags`` inside ``--ros-args`` sections of ``argv``."""
    found: list[str] = []
    in_ros_args = False
    index = 0
    while index < len(argv):
        argument = argv[index]
        if argument == "--ros-args":
            in_ros_args = True
        elif argument == "--" and in_ros_args:
            in_ros_args = False
        elif in_ros_args and argument in flags and index + 1 < len(argv):
            found.append(argv[index + 1])
            index += 1
        index += 1
    return found


def ros_args_parameter_files(argv: list[str]) -> list[str]:
    """The files named by ``--params-file`` inside ``--ros-args`` sections of ``argv``."""
    return _ros_args_values(argv, ("--params-file",))


def ros_args_assignments(argv: list[str]) -> list[str]:
    """The ``name:=value`` of every ``-p``/``--param`` inside ``--ros-args`` sections."""
    return _ros_args_values(argv, ("-p", "--param"))


def unflatten_mapping(mapping: Mapping[str, object]) -> dict[str, object]:
    """Turn ``{"a.b": 1, "c": 2}`` (ROS parameter names) into ``{"a": {"b": 1}, "c": 2}``.

    Already nested values are merged.  A key that is both a value and a group
    (``"a": 1`` and ``"a.b": 2``) is a :class:`ParameterError`.
    """
    nested: dict[str, object] = {}
    for key, value in mapping.items():
        if not isinstance(key, str):
            raise ParameterError([f"parameter names must be strings, got {key!r}"])
        parts = key.split(".")
        node = nested
        for depth, part in enumerate(parts[:-1]):
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ParameterError(
                    [f"'{'.'.join(parts[: depth + 1])}' is both a value and a group"]
                )
            node = child
        leaf = parts[-1]
        if isinstance(value, Mapping):
            value = unflatten_mapping(value)
            existing = node.get(leaf, {})
            if not isinstance(existing, dict):
                raise ParameterError([f"'{key}' is both a value and a group"])
            node[leaf] = {**existing, **value}
        else:
            if isinstance(node.get(leaf), dict):
                raise ParameterError([f"'{key}' is both a value and a group"])
            node[leaf] = value
    return nested


def flatten_mapping(mapping: Mapping[str, object], prefix: str = "") -> dict[str, object]:
    """Inverse of :func:`unflatten_mapping`: nested groups to ``"a.b.c"`` names."""
    flat: dict[str, object] = {}
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten_mapping(value, f"{name}."))
        else:
            flat[name] = value
    return flat
