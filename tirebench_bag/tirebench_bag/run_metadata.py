"""What a tirebench bag says about its run, besides the messages.

Two records, both plain string → string maps so that every tool can read them:

- :class:`RunMetadata` — parameter set (name and full YAML), controller and
  gains, maneuver, software version, start time, free-form notes (tire,
  surface, operator, ...).  Known when recording starts, so the recorder
  writes it into each MCAP file as the metadata record ``tirebench_run``
  right after the header: a recorder killed mid-run still leaves it.
- :class:`ReceptionCounts` — per topic: messages received, missed (gaps in
  the ``step`` numbers), out of order, first and last step.  Known at the
  end: record ``tirebench_counts`` and ``metadata.yaml`` custom_data.

In ``metadata.yaml`` both go under ``custom_data`` with keys ``tirebench.*``.
"""

from __future__ import annotations

import datetime as _dt
import importlib.metadata
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import yaml

from .cdr import FieldReader
from .message_definitions import normalize_type_name, parse_schema
from .yaml_document import YamlMapping

RUN_RECORD = "tirebench_run"
COUNTS_RECORD = "tirebench_counts"
RECOVERY_RECORD = "tirebench_recovery"  # what a recovery of a damaged bag lost (bag.recovery)
CUSTOM_PREFIX = "tirebench."
PACKAGES = (
    "tirebench_bringup",
    "tirebench_bag",
    "tirebench_plant",
    "tirebench_trajectory",
    "tirebench_control",
    "tirebench_msgs",
)


def _dump(value: object) -> str:
    return yaml.safe_dump(value, sort_keys=False, default_flow_style=False, allow_unicode=True)


def _load_mapping(text: str, key: str) -> YamlMapping:
    if not text:
        return {}
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as error:
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise ValueError(f"run metadata {key!r} is not YAML ({first})") from None
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(f"run metadata {key!r} must be a YAML mapping, got {text!r}")
    return value


def software_version() -> str:
    """Installed versions of the tirebench packages, e.g. ``tirebench_bringup 0.1.0, ...``."""
    parts = []
    for package in PACKAGES:
        try:
            parts.append(f"{package} {importlib.metadata.version(package)}")
        except importlib.metadata.PackageNotFoundError:
            parts.append(f"{package} (not installed)")
    return ", ".join(parts)


def parse_notes(items: list[str] | tuple[str, ...]) -> dict[str, str]:
    """``["tire=205/55 R16", "operator=ana", "dry run"]`` → mapping.

    ``key=value`` items become that entry; an item without ``=`` is free text,
    kept under ``note`` (``note_2``, ... when there are several).
    """
    notes: dict[str, str] = {}
    free = 0
    for item in items:
        key, sep, value = item.partition("=")
        if sep and key.strip() and " " not in key.strip():
            notes[key.strip()] = value.strip()
        elif item.strip():
            free += 1
            notes["note" if free == 1 else f"note_{free}"] = item.strip()
    return notes


@dataclass
class RunMetadata:
    """The run a bag holds (see module docstring).

    Attributes:
        parameter_set: name (or path) of the bench parameter set.
        parameter_set_yaml: the full text of that parameter file.
        controller: controller type (``backstepping``, ``pi``, ...).
        gains: controller gains and options.
        maneuver: maneuver preset or description.
        software_version: versions of the tirebench packages.
        start_time_ns: wall-clock start of the recording [ns since the epoch].
        notes: free-form key/value notes (tire, surface, operator, ...).
        run_id: the run identity, 16 lowercase hex digits ('' when unknown); one bag holds one run.
    """

    parameter_set: str = ""
    parameter_set_yaml: str = ""
    controller: str = ""
    gains: dict[str, object] = field(default_factory=dict)
    maneuver: str = ""
    software_version: str = ""
    start_time_ns: int = 0
    notes: dict[str, str] = field(default_factory=dict)
    run_id: str = ""
    # What ran (issue 12): mode, period, plant kind and device, every node's effective
    # parameters after --set, the maneuver's definition; YAML text ("" when not known).
    configuration: str = ""

    @property
    def effective_configuration(self) -> YamlMapping:
        """:attr:`configuration` parsed ({} when not recorded)."""
        return _load_mapping(self.configuration, "configuration")

    @property
    def start_time_iso(self) -> str:
        try:
            return _dt.datetime.fromtimestamp(self.start_time_ns / 1e9, tz=_dt.UTC).isoformat()
        except (OverflowError, OSError, ValueError):
            return f"n/a (start_time_ns {self.start_time_ns} is not a time)"

    def to_record(self) -> dict[str, str]:
        """As a string map (MCAP metadata record ``tirebench_run``; unprefixed keys)."""
        return {
            "parameter_set": self.parameter_set,
            "parameter_set_yaml": self.parameter_set_yaml,
            "controller": self.controller,
            "gains": _dump(self.gains) if self.gains else "",
            "maneuver": self.maneuver,
            "software_version": self.software_version,
            "start_time_ns": str(self.start_time_ns),
            "start_time": self.start_time_iso,
            "notes": _dump(self.notes) if self.notes else "",
            "run_id": self.run_id,
            "configuration": self.configuration,
        }

    @classmethod
    def from_record(cls, record: Mapping[str, str]) -> RunMetadata:
        """From :meth:`to_record`'s map (or the ``tirebench.*`` custom_data with the prefix
        removed)."""
        return cls(
            parameter_set=record.get("parameter_set", ""),
            parameter_set_yaml=record.get("parameter_set_yaml", ""),
            controller=record.get("controller", ""),
            gains=_load_mapping(record.get("gains", ""), "gains"),
            maneuver=record.get("maneuver", ""),
            software_version=record.get("software_version", ""),
            start_time_ns=int(record.get("start_time_ns", "0") or 0),
            notes={
                str(k): str(v) for k, v in _load_mapping(record.get("notes", ""), "notes").items()
            },
            run_id=record.get("run_id", ""),
            configuration=record.get("configuration", ""),
        )


@dataclass
class TopicCounts:
    """Reception counts of one topic, from the ``step`` numbers of its messages.

    A jump ahead counts its gap as missed at once.  If the stream then goes
    on from *before* the jump — two consecutive steps below it — the jump
    was a bogus step (``MotorCommand(step=2**64-1)``, a node of another
    bench): its gap is taken back, it counts as ``out_of_range`` and the
    sequence continues from where it was, so real gaps are still counted.  A
    single late step inside a gap stays ``out_of_order`` (never "un-missed":
    a lockstep stream that reorders is itself a fault worth seeing); a step
    equal to the previous one is ``repeated`` (a second answer for a step);
    a message of another run (``run_id``, when the recorder knows its run) is
    ``foreign_run`` and not sequenced at all.
    """

    received: int = 0
    missed: int = 0
    out_of_order: int = 0
    first_step: int | None = None
    last_step: int | None = None
    out_of_range: int = 0
    repeated: int = 0
    foreign_run: int = 0
    first_missed: int | None = None  # the first step missing (the run verdict's first step)
    _jump: tuple[int, int] | None = field(default=None, repr=False, compare=False)  # (from, to)
    _below: int | None = field(default=None, repr=False, compare=False)  # newest step under it
    _first_missed_before_jump: int | None = field(default=None, repr=False, compare=False)

    def add(self, step: int | None) -> None:
        """Count one received message with its step (``None``: type without a step)."""
        self.received += 1
        if step is None:
            return
        last = self.last_step
        if last is None:
            self.first_step = self.last_step = step
            return
        jump = self._jump
        if jump is not None:
            if jump[0] < step < jump[1]:
                if self._below is not None and step == self._below + 1:
                    self._undo_jump(jump, self._below)
                    self.last_step = step
                else:
                    self.out_of_order += 1  # tentatively: a late step inside the gap
                    self._below = step
                return
            if step > jump[1]:
                self._jump = self._below = None  # the stream went on after the jump: a real gap
        if step == last + 1:
            self.last_step = step
        elif step > last + 1:
            self._first_missed_before_jump = self.first_missed
            if self.first_missed is None:
                self.first_missed = last + 1
            self.missed += step - last - 1
            self.last_step = step
            self._jump, self._below = (last, step), None
        elif step == last:
            self.repeated += 1
        else:
            self.out_of_order += 1

    def _undo_jump(self, jump: tuple[int, int], below: int) -> None:
        """The jump to ``jump[1]`` was bogus: the stream continues from ``jump[0]`` through
        ``below``."""
        before, bogus = jump
        self.missed -= bogus - before - 1
        self.out_of_order -= 1  # ``below`` was in sequence after all
        self.out_of_range += 1
        self.missed += below - before - 1
        if below == before + 1:  # nothing was missing after all: the first miss is the earlier one
            self.first_missed = self._first_missed_before_jump
        self._jump = self._below = None


@dataclass
class ReceptionCounts:
    """Counts of every recorded topic."""

    topics: dict[str, TopicCounts] = field(default_factory=dict)

    def topic(self, name: str) -> TopicCounts:
        return self.topics.setdefault(name, TopicCounts())

    @property
    def received(self) -> int:
        return sum(c.received for c in self.topics.values())

    @property
    def missed(self) -> int:
        return sum(c.missed for c in self.topics.values())

    def to_record(self) -> dict[str, str]:
        table = {
            name: {
                "received": c.received,
                "missed": c.missed,
                "out_of_order": c.out_of_order,
                "first_step": c.first_step,
                "last_step": c.last_step,
                "out_of_range": c.out_of_range,
                "repeated": c.repeated,
                "foreign_run": c.foreign_run,
            }
            for name, c in sorted(self.topics.items())
        }
        return {
            "messages_received": str(self.received),
            "messages_missed": str(self.missed),
            "counts": _dump(table),
        }

    @classmethod
    def from_record(cls, record: Mapping[str, str]) -> ReceptionCounts:
        table = _load_mapping(record.get("counts", ""), "counts")
        return cls(
            {
                name: TopicCounts(
                    int(v["received"]),
                    int(v["missed"]),
                    int(v["out_of_order"]),
                    v.get("first_step"),
                    v.get("last_step"),
                    int(v.get("out_of_range", 0)),
                    int(v.get("repeated", 0)),
                    int(v.get("foreign_run", 0)),
                )
                for name, v in table.items()
            }
        )


def to_custom_data(record: Mapping[str, str]) -> dict[str, str]:
    """Prefix a record's keys for ``metadata.yaml`` custom_data."""
    return {CUSTOM_PREFIX + key: value for key, value in record.items()}


def from_custom_data(custom_data: Mapping[str, str]) -> dict[str, str]:
    """The ``tirebench.*`` entries of custom_data, prefix removed."""
    return {
        key[len(CUSTOM_PREFIX) :]: value
        for key, value in custom_data.items()
        if key.startswith(CUSTOM_PREFIX)
    }


def uint64_field_reader(
    type_name: str, definition: str, field: str
) -> Callable[[bytes | memoryview], int | None] | None:
    """A function reading the top-level ``uint64 <field>`` of a serialized message, or None
    when the type has no such field (or its definition does not parse)."""
    try:
        definitions = parse_schema(type_name, definition)
    except ValueError:
        return None
    root = definitions[normalize_type_name(type_name)]
    if not any(
        f.name == field and f.type_name == "uint64" and f.array is None for f in root.fields
    ):
        return None
    reader = FieldReader(definitions, type_name, (field,))

    def read(data: bytes | memoryview) -> int | None:
        values = reader.read(data)
        return None if values is None else int(values[0])

    return read


def run_id_reader(
    type_name: str, definition: str
) -> Callable[[bytes | memoryview], int | None] | None:
    """A function reading the top-level ``uint64 run_id`` of a serialized message, if the type has
    one."""
    return uint64_field_reader(type_name, definition, "run_id")


def step_reader(
    type_name: str, definition: str
) -> Callable[[bytes | memoryview], int | None] | None:
    """A function reading the top-level ``uint64 step`` of a serialized message, if the type has
    one.

    The tirebench messages carry the plant step they belong to; reception
    counts are kept by it.  Returns None for types without such a field.
    """
    return uint64_field_reader(type_name, definition, "step")
