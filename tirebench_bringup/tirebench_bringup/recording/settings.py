"""The recorder's settings: its ROS parameters, declared on its node and checked.

Checked by :meth:`RecorderSettings.problems`: a setting that does not parse or
check ends the node at start with exit status 2.  ``tirebench record`` takes
them as options too (the names with dashes,
:mod:`tirebench_bringup.recording.command_line`).

Parameters:
    output (str): bag directory to create (must not exist or be empty);
        default ``tirebench_<YYYY_MM_DD-HH_MM_SS>`` in the working directory.
    topics (str[]): topics to record; relative names resolve in the node's
        namespace.  Default: plant_state, reference, motor_command,
        controller_state, parameter_changes, /clock, /diagnostics.
    all_topics (bool, false): record every topic that appears instead
        (except ``exclude_topics``).
    exclude_topics (str[]): with all_topics; default /rosout, /parameter_events.
    compression (str, lz4): chunk compression: lz4, zstd (needs the
        ``zstandard`` package), none.
    chunk_size (int, 1048576): uncompressed bytes per chunk.
    flush_period (float, 1.0 s): close the chunk being filled at least this
        often, so that a killed recorder loses at most this much (0 = only
        when a chunk is full).
    max_bag_duration (float, 0 s): start a new MCAP file after this much
        recording time (0 = never).
    max_bag_size (int, 0 bytes): start a new MCAP file at this size (0 = never).
    history_depth (int, 0): 0 subscribes with KEEP_ALL (default: nothing is
        ever dropped in the recorder; publishers of the tirebench topics,
        RELIABLE + KEEP_ALL, wait instead); N > 0 uses KEEP_LAST N.
    stop_on_done (bool, false): close the bag and exit once the Reference
        sample with ``done`` has been recorded and every other step-numbered
        topic has reached that step (or no step-numbered message came for
        ``done_grace`` seconds).
    done_grace (float, 2.0 s): see stop_on_done.
    take_batch (int, 1000): messages taken from one subscription per
        wake-up before the next subscription gets its turn.
    gains_from (str, /tirebench/controller): when that node appears, its
        ``controller`` and ``gains.*`` / ``friction_map.*`` parameters are
        read through its parameter services and added to the run metadata
        (the effective gains: the library's defaults with its overrides);
        explicit ``controller``/``gains`` parameters of the recorder win.
        '' = do not ask.
    parameter_set (str): bench parameter set name or file; its full YAML
        text goes into the bag.
    configuration_file (str): a YAML file with the run's effective configuration (mode,
        period, plant kind, every node's parameters after overrides, the maneuver's
        definition); the launcher writes it; its text goes into the run metadata.
    parameter_file (str): the parameter file the nodes were started with
        (the launcher passes it); its text goes into the bag and, when
        parameter_set is not given, its ``name`` names the set.
    controller (str), gains (str), maneuver (str): run metadata.  ``gains``
        is ``key=value`` pairs separated by commas, or a YAML mapping text
        (``--gains "{slip_gain: 50}"``, ``-p gains:="{slip_gain: 50}"``).
        rcl reads ``-p`` values as YAML and refuses a mapping or an empty
        value; the recorder passes such values on as strings.
    notes (str or str[]): free-form notes, ``key=value`` (tire, surface,
        operator, ...) or plain text (kept under ``note``).
    run_id (str): the run identity, 16 hex digits (the launcher passes it);
        '' = take it from the first PlantState with a nonzero ``run_id``.
        Written as ``run_id`` in the run metadata of every file; messages
        whose ``run_id`` differs are counted ``foreign_run`` per topic and
        kept out of the step counting.
    lifeline, lifeline_timeout: as every node the launcher starts
        (:class:`tirebench_node.node_runtime.Lifeline`): without the
        launcher's heartbeat the recorder closes the bag (``closed_by``
        ``lifeline lost``) and exits.

Every one is declared read-only (it is read once, when recording starts),
with the description above (``ros2 param describe /tirebench/recorder NAME``).
"""

from __future__ import annotations

import datetime as _dt
import re
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import yaml
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from tirebench_bag import COMPRESSIONS, RunMetadata, parse_notes, software_version
from tirebench_bringup.support_node_tables import (
    DEFAULT_GAINS_FROM,
    RECORDER_SPECS,
)
from tirebench_model.parameters import parameter_set_path
from tirebench_node import node_runtime
from tirebench_params.parameter_file import bench_block, read_parameter_data
from tirebench_params.ranges import ParameterError


def default_output() -> str:
    """The bag directory when ``output`` is not given: ``tirebench_<YYYY_MM_DD-HH_MM_SS>``."""
    return "tirebench_" + _dt.datetime.now().strftime("%Y_%m_%d-%H_%M_%S")


def parameter_set_text(name_or_path: str) -> str:
    """The full YAML text of a parameter set given by name or path ('' if it cannot be found)."""
    if not name_or_path:
        return ""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") and path.is_file():
        return path.read_text()
    try:
        return Path(parameter_set_path(name_or_path)).read_text()
    except (LookupError, OSError, ValueError):
        return ""


def parameter_set_name(parameter_yaml: str) -> str:
    """The ``name`` a ROS parameter file gives its set ('' if none)."""
    try:
        return str(
            bench_block(read_parameter_data(parameter_yaml, "parameter set")).get("name", "")
        )
    except ParameterError:
        return ""


def parse_gains(text: str) -> dict[str, object]:
    """The ``gains`` parameter: a YAML mapping, or ``key=value`` pairs separated by commas.

    Raises:
        ValueError: neither form.
    """
    if not text.strip():
        return {}
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        value = None
    if isinstance(value, dict):
        return value
    pairs: dict[str, object] = {}
    for item in text.split(","):
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(
                f"gains {text!r} must be a YAML mapping ({{slip_gain: 50}}) or key=value pairs"
            )
        pairs[key.strip()] = yaml.safe_load(raw)
    return pairs


def run_hex(text: str) -> str:
    """The ``run_id`` parameter as 16 lowercase hex digits ('' stays '')."""
    return f"{node_runtime.parse_run_id(text):016x}" if text.strip() else ""


@dataclass
class RecorderSettings:
    """The recorder's parameters, checked (see the module docstring)."""

    output: str
    topics: list[str]
    all_topics: bool
    exclude_topics: list[str]
    compression: str
    chunk_size: int
    flush_period: float
    max_bag_duration: float
    max_bag_size: int
    history_depth: int
    stop_on_done: bool
    done_grace: float
    run: RunMetadata
    take_batch: int = 1000
    gains_from: str = DEFAULT_GAINS_FROM

    def problems(self) -> list[str]:
        found = []
        if self.compression not in COMPRESSIONS:
            found.append(
                f"compression {self.compression!r} is not one of {', '.join(COMPRESSIONS)}"
            )
        if self.chunk_size <= 0:
            found.append(f"chunk_size must be > 0 bytes, got {self.chunk_size}")
        for name, seconds in (
            ("flush_period", self.flush_period),
            ("max_bag_duration", self.max_bag_duration),
            ("done_grace", self.done_grace),
        ):
            if seconds < 0:
                found.append(f"{name} must be >= 0 s, got {seconds}")
        if self.max_bag_size < 0 or 0 < self.max_bag_size <= 1024:
            found.append(
                f"max_bag_size must be 0 (no split) or > 1024 bytes, got {self.max_bag_size}"
            )
        if self.take_batch < 1:
            found.append(f"take_batch must be >= 1, got {self.take_batch}")
        if self.history_depth < 0:
            found.append(
                f"history_depth must be 0 (KEEP_ALL) or a positive depth, got {self.history_depth}"
            )
        if not self.all_topics and not self.topics:
            found.append("topics is empty and all_topics is false: nothing to record")
        return found


def parameter_descriptions() -> dict[str, str]:
    """Each parameter's entry of the module docstring (its description, unit and default)."""
    text = (__doc__ or "").split("Parameters:\n", 1)[1].split("\n\n", 1)[0]
    found: dict[str, str] = {}
    names: list[str] = []
    for line in text.splitlines():
        if line.startswith("    ") and not line.startswith("     ") and "): " in line:
            head, rest = line.strip().split("): ", 1)
            names = re.findall(r"(\w+) \(", head)
            for name in names:
                found[name] = rest
        elif names:
            for name in names:
                found[name] += " " + line.strip()
    return {name: " ".join(value.split()) for name, value in found.items()}


class _Declarations:
    """Declares the recorder's parameters on its node, read-only, each with its description and
    the default of its table (the one the launcher checks a launch with:
    :data:`tirebench_bringup.support_node_tables.RECORDER_SPECS`), and gives each value back as
    the type its default has."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.descriptions = parameter_descriptions()
        self.defaults = {spec.name: spec.default for spec in RECORDER_SPECS}

    def value(self, name: str, default: object, dynamic: bool = False) -> object:
        descriptor = ParameterDescriptor(
            description=self.descriptions.get(name, ""), read_only=True, dynamic_typing=dynamic
        )
        value: object = self.node.declare_parameter(name, default, descriptor).value
        return value

    def text(self, name: str) -> str:
        value = self.value(name, self.defaults[name])
        assert isinstance(value, str)  # rclpy keeps a statically typed parameter's type
        return value

    def flag(self, name: str) -> bool:
        value = self.value(name, self.defaults[name])
        assert isinstance(value, bool)  # rclpy keeps a statically typed parameter's type
        return value

    def integer(self, name: str) -> int:
        value = self.value(name, self.defaults[name])
        assert isinstance(value, int)  # rclpy keeps a statically typed parameter's type
        return value

    def names(self, name: str) -> list[str]:
        value = self.value(name, self.defaults[name])
        assert isinstance(value, (list, tuple))  # rclpy keeps a statically typed parameter's type
        return [t for t in value if t]

    def seconds(self, name: str) -> float:
        # -p flush_period:=1 arrives as an integer: accept it for a duration.
        value = self.value(name, self.defaults[name], dynamic=True)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name} must be a number of seconds, got {value!r}")
        return float(value)

    def notes(self) -> list[str]:
        # Notes may come as one string or a string array (-p notes:=tire=slick or
        # -p notes:="['tire=slick', 'operator=ana']"): dynamically typed.
        raw = self.value("notes", None, dynamic=True)
        if isinstance(raw, str):
            return [raw]
        if not raw:
            return []
        if not isinstance(raw, Iterable):  # a number or true: neither a note nor notes
            raise TypeError(f"'{type(raw).__name__}' object is not iterable")
        return [str(n) for n in raw]


def declare_settings(node: Node) -> RecorderSettings:
    """Declare the recorder's parameters on ``node`` and read them.

    Raises:
        ValueError: gains or notes that do not parse, a configuration file that cannot be read.
    """
    declared = _Declarations(node)
    notes = declared.notes()
    parameter_set = declared.text("parameter_set")
    parameter_file = declared.text("parameter_file")
    configuration_file = declared.text("configuration_file")
    try:
        configuration = (
            Path(configuration_file).read_text(encoding="utf-8") if configuration_file else ""
        )
    except OSError as error:
        raise ValueError(
            f"configuration_file {configuration_file!r} cannot be read: {error}"
        ) from None
    parameter_yaml = parameter_set_text(parameter_file or parameter_set)
    if not parameter_set and parameter_yaml:
        parameter_set = parameter_set_name(parameter_yaml) or parameter_file
    run = RunMetadata(
        parameter_set=parameter_set,
        parameter_set_yaml=parameter_yaml,
        controller=declared.text("controller"),
        gains=parse_gains(declared.text("gains")),
        maneuver=declared.text("maneuver"),
        software_version=software_version(),
        start_time_ns=time.time_ns(),
        notes=parse_notes([n for n in notes if n]),
        run_id=run_hex(declared.text("run_id")),
        configuration=configuration,
    )
    return RecorderSettings(
        output=declared.text("output") or default_output(),
        topics=declared.names("topics"),
        all_topics=declared.flag("all_topics"),
        exclude_topics=declared.names("exclude_topics"),
        compression=declared.text("compression"),
        chunk_size=declared.integer("chunk_size"),
        flush_period=declared.seconds("flush_period"),
        max_bag_duration=declared.seconds("max_bag_duration"),
        max_bag_size=declared.integer("max_bag_size"),
        history_depth=declared.integer("history_depth"),
        stop_on_done=declared.flag("stop_on_done"),
        done_grace=declared.seconds("done_grace"),
        run=run,
        take_batch=declared.integer("take_batch"),
        gains_from=declared.text("gains_from"),
    )
