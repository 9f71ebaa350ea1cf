"""The recorder: tirebench topics into a rosbag2-layout MCAP bag.

Run as a node (the launcher does this)::

    recorder_node --ros-args -p output:=runs/cruise_8 -p parameter_set:=bench \\
        -p controller:=backstepping -p gains:=slip_gain=50,current_gain=500 \\
        -p maneuver:=constant_8 -p notes:="['tire=slick 100 mm', 'surface=steel', 'operator=ana']"

or as ``tirebench record -o DIR [--note key=value ...] [...]`` (the options
below with dashes; ``tirebench record --help``).  Node name
``/tirebench/recorder``.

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
with the description above.

What it writes: see :mod:`tirebench_bag.writer` and docs/recording.md.
The tirebench topics (and /clock, /diagnostics), whose types are known, are
subscribed at start — before anything is published, so a launcher can wait
for the recorder's subscriptions and lose nothing — with RELIABLE, VOLATILE,
KEEP_ALL, and enter the bag with their first message (with the QoS and type
hash their publishers offer).  Other topics are subscribed once a publisher
appears, with the QoS those publishers offer (RELIABLE if all are,
TRANSIENT_LOCAL if all are, as rosbag2 adapts) and KEEP_ALL history; messages are taken as CDR bytes
(raw subscription) and written unchanged with log_time = receive time and
publish_time = the message's header stamp (or its Clock time; the receive
time for types without a stamp).  The recorder takes them by hand from one
reused wait set (:class:`tirebench_node.node_runtime.MessageWaiter`, as the
bench nodes do) instead of through the executor, whose per-wake-up cost in
Python (rebuilding its wait set from every entity) was most of the
recorder's CPU in a lockstep run, where messages come one at a time.

Counting: every received message is counted per topic; for types with a
``uint64 step`` field, gaps in the step sequence are counted as missed and
repeats/late steps as out of order.  The counts and the run metadata are
written into ``metadata.yaml`` custom_data (``tirebench.*``) and MCAP
metadata records (``tirebench_run`` at the start of every file,
``tirebench_counts`` at the end).

Readiness: the recorder logs ``<topic>: N publisher(s) matched`` whenever
the number of publishers a subscription has matched (reader side) changes;
a launcher that waits for those lines before starting a maneuver knows the
recorder will get its first samples (a subscription merely visible in the
graph may not have matched the writer yet).

SIGINT and SIGTERM close the bag properly (summary, ``metadata.yaml``);
``tirebench.closed_by`` says how the recording ended.

A write that fails (a full disk: ENOSPC; an I/O error) ends the recording:
the MCAP file keeps every record written before (it ends on a record
boundary), a 64 KiB reserve file is given back so that ``metadata.yaml`` can
still be written, with ``tirebench.closed_by: write error`` and
``tirebench.write_error`` naming the cause, the counts of what was received,
and the log line ``recorder: disk full (ENOSPC) ...``; the exit status is
:data:`EXIT_WRITE_FAILED` (5).  ``tirebench recover`` completes the bag.

Exit status: 0 closed normally; 2 bad settings; 5 the bag could not be
written (disk full or I/O error).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import re
import secrets
import struct
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from rclpy.node import Node
from rclpy.subscription import Subscription

from tirebench_bag.cdr import FieldReader
from tirebench_bag.errors import BagError
from tirebench_bag.message_definitions import (
    DefinitionNotFound,
    full_definition_text,
    message_class,
    normalize_type_name,
    parse_schema,
    type_description_hash,
)
from tirebench_bag.run_metadata import (
    COUNTS_RECORD,
    RUN_RECORD,
    ReceptionCounts,
    RunMetadata,
    parse_notes,
    run_id_reader,
    software_version,
    step_reader,
    to_custom_data,
)
from tirebench_bag.writer import COMPRESSIONS, BagWriteError, BagWriter
from tirebench_bringup.verdict import PLANT_STATE_FIELDS, EventCollector
from tirebench_model.cli_flags import DEPRECATED_OUT, add_out_option, add_params_option
from tirebench_node import node_runtime, topic_names
from tirebench_node.node_runtime import ManualTakeGroup, MessageWaiter

NODE_NAME = "recorder"
NAMESPACE = "/" + topic_names.NAMESPACE
DEFAULT_TOPICS = list(topic_names.RECORDED_TOPICS)
VERDICT_TYPE = topic_names.RUN_VERDICT_TYPE
PLANT_TYPE = topic_names.TOPIC_TYPES[topic_names.PLANT_STATE]
CONTROLLER_TYPE = topic_names.TOPIC_TYPES[topic_names.CONTROLLER_STATE]
DEFAULT_EXCLUDES = ["/rosout", "/parameter_events"]
REFERENCE_TYPE = topic_names.TOPIC_TYPES[topic_names.REFERENCE]
#: MCAP metadata record listing the accepted runtime parameter changes (``changes``: a YAML list).
PARAMETER_CHANGES_RECORD = "tirebench_parameter_changes"
PLANT_STATE_TYPE = PLANT_TYPE
_STAMP_TYPES = ("std_msgs/msg/Header", "builtin_interfaces/msg/Time")


EXIT_WRITE_FAILED = 5  # the bag could not be written (disk full, I/O error)
WRITE_RESERVE = 64 * 1024  # [bytes] given back on a failed write, for metadata.yaml


def default_output() -> str:
    return "tirebench_" + _dt.datetime.now().strftime("%Y_%m_%d-%H_%M_%S")


def parameter_set_text(name_or_path: str) -> str:
    """The full YAML text of a parameter set given by name or path ('' if it cannot be found)."""
    if not name_or_path:
        return ""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") and path.is_file():
        return path.read_text()
    try:
        from tirebench_model.parameters import parameter_set_path

        return Path(parameter_set_path(name_or_path)).read_text()
    except (ImportError, LookupError, OSError, ValueError):
        return ""


def _set_name(parameter_yaml: str) -> str:
    """The ``name`` a ROS parameter file gives its set ('' if none)."""
    from tirebench_model.parameters import ParameterError
    from tirebench_params.parameter_file import bench_block, read_parameter_data

    try:
        return str(
            bench_block(read_parameter_data(parameter_yaml, "parameter set")).get("name", "")
        )
    except ParameterError:
        return ""


def parse_gains(text: str) -> dict[str, Any]:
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
    pairs: dict[str, Any] = {}
    for item in text.split(","):
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(
                f"gains {text!r} must be a YAML mapping ({{slip_gain: 50}}) or key=value pairs"
            )
        pairs[key.strip()] = yaml.safe_load(raw)
    return pairs


def _run_hex(text: str) -> str:
    """The ``run_id`` parameter as 16 lowercase hex digits ('' stays '')."""
    return f"{node_runtime.parse_run_id(text):016x}" if text.strip() else ""


def _stamp_reader(type_name: str, definition: str) -> Callable[[bytes], int] | None:
    """ns of the header stamp (or Clock time) of a serialized message, when the type starts with
    one."""
    try:
        root = parse_schema(type_name, definition)[normalize_type_name(type_name)]
    except ValueError:
        return None
    if not root.fields or root.fields[0].array is not None:
        return None
    first = root.fields[0].type_name
    if first not in _STAMP_TYPES:
        return None
    little, big = struct.Struct("<iI"), struct.Struct(">iI")

    def read(data: bytes) -> int:
        sec, nanosec = (little if data[1] & 1 else big).unpack_from(data, 4)
        return sec * 1_000_000_000 + nanosec

    return read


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
    gains_from: str = "/tirebench/controller"

    def problems(self) -> list[str]:
        found = []
        if self.compression not in COMPRESSIONS:
            found.append(
                f"compression {self.compression!r} is not one of {', '.join(COMPRESSIONS)}"
            )
        if self.chunk_size <= 0:
            found.append(f"chunk_size must be > 0 bytes, got {self.chunk_size}")
        for name in ("flush_period", "max_bag_duration", "done_grace"):
            if getattr(self, name) < 0:
                found.append(f"{name} must be >= 0 s, got {getattr(self, name)}")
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


def _parameter_descriptions() -> dict[str, str]:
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


def declare_settings(node: Any) -> RecorderSettings:
    """Declare the recorder's parameters on ``node`` and read them.

    Raises:
        ValueError: gains or notes that do not parse.
    """
    from rcl_interfaces.msg import ParameterDescriptor

    descriptions = _parameter_descriptions()

    def described(name: str, dynamic: bool = False) -> Any:
        return ParameterDescriptor(
            description=descriptions.get(name, ""), read_only=True, dynamic_typing=dynamic
        )

    def get(name: str, default: Any) -> Any:
        return node.declare_parameter(name, default, described(name)).value

    def seconds(name: str, default: float) -> float:
        # -p flush_period:=1 arrives as an integer: accept it for a duration.
        value = node.declare_parameter(name, default, described(name, dynamic=True)).value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name} must be a number of seconds, got {value!r}")
        return float(value)

    # Notes may come as one string or a string array (-p notes:=tire=slick or
    # -p notes:="['tire=slick', 'operator=ana']"): dynamically typed.
    raw_notes = node.declare_parameter("notes", None, described("notes", dynamic=True)).value
    notes = [raw_notes] if isinstance(raw_notes, str) else [str(n) for n in (raw_notes or [])]
    parameter_set = get("parameter_set", "")
    parameter_file = get("parameter_file", "")
    configuration_file = get("configuration_file", "")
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
        parameter_set = _set_name(parameter_yaml) or parameter_file
    run = RunMetadata(
        parameter_set=parameter_set,
        parameter_set_yaml=parameter_yaml,
        controller=get("controller", ""),
        gains=parse_gains(get("gains", "")),
        maneuver=get("maneuver", ""),
        software_version=software_version(),
        start_time_ns=time.time_ns(),
        notes=parse_notes([n for n in notes if n]),
        run_id=_run_hex(str(get("run_id", ""))),
        configuration=configuration,
    )
    return RecorderSettings(
        output=get("output", "") or default_output(),
        topics=[t for t in get("topics", DEFAULT_TOPICS) if t],
        all_topics=get("all_topics", False),
        exclude_topics=[t for t in get("exclude_topics", DEFAULT_EXCLUDES) if t],
        compression=get("compression", "lz4"),
        chunk_size=get("chunk_size", 1 << 20),
        flush_period=seconds("flush_period", 1.0),
        max_bag_duration=seconds("max_bag_duration", 0.0),
        max_bag_size=get("max_bag_size", 0),
        history_depth=get("history_depth", 0),
        stop_on_done=get("stop_on_done", False),
        done_grace=seconds("done_grace", 2.0),
        run=run,
        take_batch=get("take_batch", 1000),
        gains_from=get("gains_from", "/tirebench/controller"),
    )


class NodeParameterFetch:
    """Every parameter of one node, read through its parameter services without blocking
    (:meth:`step` once per discovery tick; ``values`` is set when done)."""

    def __init__(self, node: Any, target: str) -> None:
        from rcl_interfaces.srv import GetParameters, ListParameters

        self.node, self.target = node, target
        self.lister = node.create_client(ListParameters, f"{target}/list_parameters")
        self.getter = node.create_client(GetParameters, f"{target}/get_parameters")
        self.future: Any = None
        self.sent = 0.0
        self.names: list[str] = []
        self.values: dict[str, Any] | None = None

    #: A request unanswered this long is sent again [s]: a server that has matched the
    #: request but not yet the response channel drops its answer (DDS discovery per endpoint).
    RETRY = 2.0

    def step(self) -> bool:
        """Advance; True once the values are in (the clients are then destroyed)."""
        from rcl_interfaces.srv import GetParameters, ListParameters
        from rclpy.parameter import parameter_value_to_python

        if self.values is not None:
            return True
        now = time.monotonic()
        if self.future is not None and not self.future.done() and now - self.sent > self.RETRY:
            self.future.cancel()
            self.future, self.names = None, []
        if self.future is None:
            if self.lister.service_is_ready() and self.getter.service_is_ready():
                self.future, self.sent = self.lister.call_async(ListParameters.Request()), now
        elif not self.names and self.future.done():
            self.names = list(self.future.result().result.names) or ["use_sim_time"]
            self.future, self.sent = (
                self.getter.call_async(GetParameters.Request(names=self.names)),
                now,
            )
        elif self.names and self.future.done():
            self.values = {
                name: parameter_value_to_python(value)
                for name, value in zip(self.names, self.future.result().values, strict=True)
            }
            self.node.destroy_client(self.lister)
            self.node.destroy_client(self.getter)
            return True
        return False


class _Topic:
    """One recorded topic: its bag id (None until it is in the bag) and its field readers."""

    __slots__ = (
        "name",
        "type_name",
        "bag_id",
        "definition",
        "stamp",
        "step",
        "subscription",
        "done",
        "matched",
        "record",
        "run",
        "events",
    )

    def __init__(self, name: str, type_name: str, bag_id: int | None, definition: str) -> None:
        self.name = name
        self.type_name = type_name
        self.bag_id = bag_id
        self.definition = definition
        self.stamp: Callable[[bytes], int] | None = None
        self.step: Callable[[bytes], int | None] | None = None
        self.run: Callable[[bytes], int | None] | None = None
        self.done: FieldReader | None = None
        self.subscription: Any = None
        self.matched = 0
        self.record: Callable[[bytes], None] | None = None
        self.events: Callable[[bytes], None] | None = None  # feeds the recorder's own verdict


class Recorder:
    """The recorder node's logic (rclpy objects passed in, so it can be tested in-process)."""

    def __init__(self, node: Any, settings: RecorderSettings) -> None:
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        self._qos = (QoSProfile, HistoryPolicy, ReliabilityPolicy, DurabilityPolicy)
        self.node = node
        self.settings = settings
        self.counts = ReceptionCounts()
        self.topics: dict[str, _Topic] = {}
        self.closed_by = "end"
        self.done_step: int | None = None
        self.done_time: float | None = None
        self.launcher_verdict: Any = None  # the Verdict the launcher sent on run_verdict, if any
        # Without a launcher's verdict the recorder judges from what it recorded (same policy).
        self.collector = EventCollector(last_step=2**63 - 2)
        self.last_progress = 0.0  # monotonic time of the last step-numbered message
        self.run_id = int(settings.run.run_id, 16) if settings.run.run_id else None
        if not settings.run.run_id:
            # No run identity given: until the plant's state names its run (_learn_run), this
            # recording is its own, so its files still show they belong together (the loader
            # refuses files without one beside others).
            settings.run.run_id = secrets.token_hex(8)
        self.writer = BagWriter(
            settings.output,
            compression=settings.compression,
            chunk_size=settings.chunk_size,
            max_file_duration=settings.max_bag_duration or None,
            max_file_size=settings.max_bag_size or None,
            custom_data=to_custom_data(settings.run.to_record()),
            reserve=WRITE_RESERVE,
        )
        self.writer.add_file_metadata(RUN_RECORD, settings.run.to_record())
        self.wanted = [self._resolve(t) for t in settings.topics]
        self.known_types = self._known_types()
        self._hand_taken = ManualTakeGroup()
        self._last_flush = time.monotonic()
        self._fetch_state = "idle"
        self._fetch_client: Any = None  # rclpy.parameter_client.AsyncParameterClient of gains_from
        self._fetch_future: Any = None
        self.parameter_changes: list[bytes] = []  # serialized ParameterEvents of parameter_changes
        self.step_grid: list[tuple[int | None, int] | None] = [
            None,
            None,
        ]  # (step, stamp ns) first / newest
        self._fetch_names: list[str] = []
        # Without a configuration from the launcher (`tirebench record`), the bench nodes'
        # own parameters are the effective configuration: read them when they appear.
        self._configuration_fetches = (
            []
            if settings.run.configuration
            else [
                NodeParameterFetch(node, f"{NAMESPACE}/{name}")
                for name in ("plant", "driver", "trajectory", "controller")
            ]
        )
        self.discover()

    # -- topics -------------------------------------------------------------
    def _known_types(self) -> dict[str, str]:
        """Topic → type for the tirebench graph's topics (subscribed before any publisher
        exists)."""
        known = {
            topic_names.CLOCK: topic_names.CLOCK_TYPE,
            topic_names.DIAGNOSTICS: topic_names.DIAGNOSTICS_TYPE,
            self._resolve(topic_names.RUN_VERDICT): VERDICT_TYPE,
        }
        for topic, type_name in topic_names.TOPIC_TYPES.items():
            known[self._resolve(topic)] = type_name
        return known

    def _resolve(self, topic: str) -> str:
        if topic.startswith("/"):
            return topic
        namespace = self.node.get_namespace().rstrip("/")
        return f"{namespace}/{topic}"

    def discover(self) -> None:
        """Subscribe to wanted topics (known types at once, others when a publisher appears);
        log every change in the number of publishers each subscription has matched."""
        for topic in self.topics.values():
            if topic.subscription is None:
                continue
            matched = topic.subscription.get_publisher_count()
            if matched != topic.matched:
                topic.matched = matched
                self.node.get_logger().info(f"{topic.name}: {matched} publisher(s) matched")
        self._fetch_controller_parameters()
        self._fetch_configuration()
        types = dict(self.node.get_topic_names_and_types())
        if self.settings.all_topics:
            candidates = [t for t in types if t not in self.settings.exclude_topics]
        else:
            candidates = self.wanted
        for name in candidates:
            if name in self.topics:
                continue
            known = self.known_types.get(name)
            if known is not None:
                self._subscribe(name, known, None)
                continue
            publishers = self.node.get_publishers_info_by_topic(name) if name in types else []
            if publishers:
                self._subscribe(name, types[name][0], publishers)

    def _fetch_configuration(self) -> None:
        """Record the nodes' parameters as the run's configuration, each as it comes in."""
        done = [f for f in self._configuration_fetches if f.step()]
        if not done:
            return
        self._configuration_fetches = [f for f in self._configuration_fetches if f not in done]
        run = self.settings.run
        configuration = run.effective_configuration or {
            "source": "read from the bench nodes' parameter services by the recorder",
            "nodes": {},
        }
        for fetch in done:
            name = fetch.target.rsplit("/", 1)[1]
            assert fetch.values is not None  # step() returned True: the values are in
            values = {k: v for k, v in sorted(fetch.values.items())}
            key = "plant" if name == "driver" else name
            configuration["nodes"][key] = values
            if key == "plant":
                configuration["plant"] = {
                    "kind": "driver" if name == "driver" else "simulated",
                    **({"device": values.get("device")} if name == "driver" else {}),
                }
                configuration["mode"] = values.get("mode", "hardware" if name == "driver" else "?")
                configuration["control_period"] = values.get("control_period")
            if key == "trajectory":
                configuration["maneuver"] = {
                    "name": values.get("maneuver"),
                    "set": values.get("maneuver_set", ""),
                }
        run.configuration = yaml.safe_dump(configuration, sort_keys=False)
        if not run.parameter_set and "plant" in configuration["nodes"]:
            run.parameter_set = str(configuration["nodes"]["plant"].get("name", ""))
        record = run.to_record()
        self.writer.add_file_metadata(RUN_RECORD, record)  # the loader takes the last one
        for key, value in to_custom_data(record).items():
            self.writer.set_custom_data(key, value)
        self.node.get_logger().info(
            "run configuration: parameters of " + ", ".join(f.target for f in done)
        )

    def _fetch_controller_parameters(self) -> None:
        """Ask the controller node for its kind, gains and map through rclpy's parameter client
        (non-blocking: each discovery tick looks whether the answer is in)."""
        target = self.settings.gains_from
        if not target or self._fetch_state == "done":
            return
        from rclpy.parameter import parameter_value_to_python
        from rclpy.parameter_client import AsyncParameterClient

        if self._fetch_client is None:
            self._fetch_client = AsyncParameterClient(self.node, target)
        client = self._fetch_client
        if self._fetch_future is None:
            if client.services_are_ready():
                self._fetch_future = client.list_parameters(
                    prefixes=["gains", "friction_map"], depth=0
                )
            return
        if not self._fetch_future.done():
            return
        answer = self._fetch_future.result()
        if not self._fetch_names:  # the list came: now the values, "controller" included
            self._fetch_names = ["controller", *answer.result.names]
            self._fetch_future = client.get_parameters(self._fetch_names)
            return
        values = {
            name: parameter_value_to_python(value)
            for name, value in zip(self._fetch_names, answer.values, strict=True)
        }
        self._fetch_state = "done"
        self._note_controller(target, values)

    def _note_controller(self, source: str, values: dict[str, Any]) -> None:
        run = self.settings.run
        kind = str(values.get("controller", "") or "")
        overrides = {k[len("gains.") :]: v for k, v in values.items() if k.startswith("gains.")}
        friction_map = {
            k[len("friction_map.") :]: v for k, v in values.items() if k.startswith("friction_map.")
        }
        effective: dict[str, Any] = dict(overrides)
        try:
            import dataclasses

            from tirebench_control.controller_registry import controller_kinds, gains_for

            # a kind the node did not name reads as the backstepping law's gains
            known = kind if kind in controller_kinds() else "backstepping"
            effective = dataclasses.asdict(gains_for(known, overrides))
        except Exception:  # noqa: BLE001 (metadata only: keep what the node said)
            pass
        if friction_map:
            effective["friction_map"] = friction_map
        changed = False
        if not run.controller and kind:
            run.controller, changed = kind, True
        if not run.gains and effective:
            run.gains, changed = effective, True
        if changed:
            record = run.to_record()
            self.writer.add_file_metadata(RUN_RECORD, record)  # the loader takes the last one
            for key, value in to_custom_data(record).items():
                self.writer.set_custom_data(key, value)
            self.node.get_logger().info(
                f"run metadata: controller {run.controller!r}, gains from {source}"
            )

    def _subscribe(self, name: str, type_name: str, publishers: list[Any] | None) -> None:
        """Subscribe ``name``; with ``publishers`` None (a known type, no publisher yet) the QoS is
        the bench's (RELIABLE, VOLATILE) and the topic enters the bag with its first message."""
        QoSProfile, HistoryPolicy, ReliabilityPolicy, DurabilityPolicy = self._qos
        try:
            topic_class = message_class(type_name)
            definition = full_definition_text(type_name)
        except (ImportError, AttributeError, DefinitionNotFound, ValueError) as error:
            self.node.get_logger().error(
                f"not recording {name}: type {type_name} is not available here ({error})"
            )
            self.topics[name] = _Topic(name, type_name, None, definition="")
            return
        offered = [p.qos_profile for p in publishers or []]
        reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
        latched = bool(offered) and all(
            q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered
        )
        depth = self.settings.history_depth
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST if depth > 0 else HistoryPolicy.KEEP_ALL,
            depth=depth if depth > 0 else 1000,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )
        topic = _Topic(name, type_name, None, definition=definition)
        if normalize_type_name(type_name) == REFERENCE_TYPE:
            topic.done = FieldReader(
                parse_schema(type_name, definition), type_name, ("step", "done")
            )
        topic.events = self._event_reader(type_name, definition)
        topic.stamp = _stamp_reader(type_name, definition)
        topic.step = step_reader(type_name, definition)
        topic.run = run_id_reader(type_name, definition)
        if publishers:
            self._add_to_bag(topic, publishers)
        self.counts.topic(name)
        topic.record = self._recorder_for(topic)
        topic.subscription = self.node.create_subscription(
            topic_class, name, topic.record, qos, raw=True, callback_group=self._hand_taken
        )
        self.topics[name] = topic
        self.node.get_logger().info(
            f"recording {name} [{type_name}] ({'reliable' if reliable else 'best effort'}, "
            f"{'keep all' if depth == 0 else f'keep last {depth}'})"
        )

    def _event_reader(self, type_name: str, definition: str) -> Callable[[bytes], None] | None:
        """For PlantState and ControllerState: read the verdict's flags and counters of each message
        (a few fields by layout, not a full deserialization) into the recorder's EventCollector."""
        from types import SimpleNamespace

        fields = {PLANT_TYPE: PLANT_STATE_FIELDS, CONTROLLER_TYPE: ("step", "input_fault")}.get(
            normalize_type_name(type_name)
        )
        if fields is None:
            return None
        reader = FieldReader(parse_schema(type_name, definition), type_name, fields)
        feed = (
            self.collector.plant_state
            if fields is PLANT_STATE_FIELDS
            else self.collector.controller_state
        )

        def read(data: bytes) -> None:
            values = reader.read(data)
            if values is not None:
                feed(SimpleNamespace(**dict(zip(fields, values, strict=True))))

        return read

    def _add_to_bag(self, topic: _Topic, publishers: list[Any]) -> int:
        """Register the topic in the bag with the QoS and type hash its publishers offer; its id."""
        hashes = {str(p.topic_type_hash) for p in publishers} - {"INVALID"}
        type_hash = hashes.pop() if len(hashes) == 1 else type_description_hash(topic.type_name)
        topic.bag_id = self.writer.add_topic(
            topic.name,
            topic.type_name,
            offered_qos_profiles=[p.qos_profile for p in publishers],
            type_hash=type_hash,
            definition=topic.definition,
        )
        return topic.bag_id

    def _recorder_for(self, topic: _Topic) -> Callable[[bytes], None]:
        record = self._plain_recorder_for(topic)
        if topic.type_name == "rcl_interfaces/msg/ParameterEvent" and topic.name.endswith(
            "/parameter_changes"
        ):

            def record_change(data: bytes, record: Callable[[bytes], None] = record) -> None:
                record(data)
                self.parameter_changes.append(data)

            return record_change
        if topic.type_name == "tirebench_msgs/msg/PlantState" and topic.step and topic.stamp:
            read_stamp, read_step = topic.stamp, topic.step

            def record_state(data: bytes, record: Callable[[bytes], None] = record) -> None:
                record(data)
                # (step, bench time) of the first and newest state: the bench's step grid, to
                # give each announced parameter change the step its stamp stands for.
                pair = (read_step(data), read_stamp(data))
                if self.step_grid[0] is None:
                    self.step_grid[0] = pair
                self.step_grid[1] = pair

            return record_state
        return record

    def parameter_change_lines(self) -> list[str]:
        """``step K: NODE NAME = VALUE`` for every change announced on parameter_changes."""
        from rcl_interfaces.msg import ParameterEvent
        from rclpy.parameter import parameter_value_to_python
        from rclpy.serialization import deserialize_message

        first, last = self.step_grid
        lines = []
        for data in self.parameter_changes:
            event = deserialize_message(bytes(data), ParameterEvent)
            stamp = event.stamp.sec * 1_000_000_000 + event.stamp.nanosec
            # A state without a step field reads as step None: no grid to place the change on.
            first_step = None if first is None else first[0]
            last_step = None if last is None else last[0]
            if (
                first is not None
                and last is not None
                and first_step is not None
                and last_step is not None
                and last_step != first_step
            ):
                period = (last[1] - first[1]) / (last_step - first_step)
                where = f"step {first_step + round((stamp - first[1]) / period)}"
            else:
                where = f"t = {stamp * 1e-9:.9g} s"
            for parameter in event.changed_parameters:
                value = parameter_value_to_python(parameter.value)
                lines.append(f"{where}: {event.node} {parameter.name} = {value!r}")
        return lines

    def _plain_recorder_for(self, topic: _Topic) -> Callable[[bytes], None]:
        write = self.writer.write
        counts = self.counts.topic(topic.name)
        read_stamp, read_step, read_run = topic.stamp, topic.step, topic.run
        learns_run = normalize_type_name(topic.type_name) == PLANT_STATE_TYPE
        clock = time.time_ns
        verdict_topic = self._resolve(topic_names.RUN_VERDICT)

        def record(data: bytes) -> None:
            received = clock()
            bag_id = topic.bag_id
            if bag_id is None:  # first message of an eagerly subscribed topic
                bag_id = self._add_to_bag(topic, self.node.get_publishers_info_by_topic(topic.name))
            foreign = False
            if read_run is not None:
                run = read_run(data)
                if self.run_id is None and learns_run and run:
                    self._learn_run(run)
                foreign = self.run_id is not None and run != self.run_id
            # Counted before it is written: a write that fails (disk full) after the message went
            # into the bag's last chunk must not leave the bag holding more than was received.
            if foreign:
                counts.received += 1
                counts.foreign_run += 1
            else:
                counts.add(read_step(data) if read_step else None)
            write(bag_id, data, received, read_stamp(data) if read_stamp else received)
            if foreign:
                return
            if read_step is not None:
                self.last_progress = time.monotonic()
            if topic.name == verdict_topic:
                self._on_verdict(data)
            if topic.events is not None:
                topic.events(data)
            if topic.done is not None:
                values = topic.done.read(data)
                if values is not None and values[1]:
                    self.done_step = int(values[0])
                    self.done_time = time.monotonic()
                    self.collector.last_step = self.done_step  # the run ends there

        return record

    def _learn_run(self, run_id: int) -> None:
        """No run_id parameter: the run is the plant's (its first nonzero run_id)."""
        self.run_id = run_id
        run = self.settings.run
        run.run_id = f"{run_id:016x}"
        record = run.to_record()
        self.writer.add_file_metadata(RUN_RECORD, record)  # the loader takes the last one
        for key, value in to_custom_data(record).items():
            self.writer.set_custom_data(key, value)
        self.node.get_logger().info(f"recording run {run.run_id} (from the plant's state)")

    @property
    def subscriptions(self) -> list[Any]:
        """The subscriptions to wait on (they grow as topics are discovered)."""
        return [t.subscription for t in self.topics.values() if t.subscription is not None]

    def take_messages(self) -> int:
        """Record what has arrived: up to ``take_batch`` messages of each topic in turn."""
        taken = 0
        batch = self.settings.take_batch
        for topic in list(self.topics.values()):
            if topic.subscription is None or topic.record is None:
                continue
            for _ in range(batch):
                data = MessageWaiter.take(topic.subscription)
                if data is None:
                    break
                topic.record(data)
                taken += 1
        return taken

    # -- the loop -----------------------------------------------------------
    def finished(self) -> bool:
        """With stop_on_done: the maneuver's last step is in on every step-numbered topic."""
        if not self.settings.stop_on_done or self.done_step is None:
            return False
        assert self.done_time is not None
        # The grace runs from the last step-numbered message, not from the done sample:
        # a recorder still working through its queue (a loaded machine) is not cut off.
        if time.monotonic() - max(self.done_time, self.last_progress) > self.settings.done_grace:
            return True
        for name, counts in self.counts.topics.items():
            if self.topics[name].step is not None and (counts.last_step or -1) < self.done_step:
                return False
        return True

    def tick(self) -> None:
        """Periodic work between callbacks: discovery and the crash-bounding flush."""
        now = time.monotonic()
        if self.settings.flush_period > 0 and now - self._last_flush >= self.settings.flush_period:
            self.writer.flush()
            self._last_flush = now

    # -- the run verdict (tirebench_bringup.verdict) ---------------------------
    def _on_verdict(self, data: bytes) -> None:
        """The launcher's verdict: into the bag at once (a recorder killed later keeps it)."""
        from diagnostic_msgs.msg import DiagnosticStatus
        from rclpy.serialization import deserialize_message

        from tirebench_bringup.verdict import Verdict

        try:
            self.launcher_verdict = Verdict.from_record(
                {
                    kv.key: kv.value
                    for kv in deserialize_message(bytes(data), DiagnosticStatus).values
                }
            )
        except (ValueError, KeyError, TypeError) as error:
            self.node.get_logger().error(f"run_verdict message is not a verdict: {error}")
            return
        self._write_verdict(self.launcher_verdict)
        self.node.get_logger().info(
            f"run verdict from the launcher: {self.launcher_verdict.headline()}"
        )

    def _write_verdict(self, verdict: Any) -> None:
        from tirebench_bringup.verdict import VERDICT_RECORD

        self.writer.add_file_metadata(
            VERDICT_RECORD, verdict.to_record()
        )  # the loader takes the last one
        for key, value in verdict.to_custom_data().items():
            self.writer.set_custom_data(key, value)

    def reception_events(self) -> list[Any]:
        """The recorder's own events: messages missed by step number, steps out of order."""
        from tirebench_bringup.verdict import RunEvent

        events = []
        for name, counts in sorted(self.counts.topics.items()):
            if counts.missed:
                events.append(
                    RunEvent("missed_message", counts.first_missed, counts.missed, detail=name)
                )
            if counts.out_of_order:
                events.append(RunEvent("out_of_order", None, counts.out_of_order, detail=name))
        if self.writer.failure is not None:
            events.append(
                RunEvent("recorder_write_error", None, 1, detail=str(self.writer.failure))
            )
        return events

    def stop_reason(self, signal_name: str) -> str:
        """What ``closed_by`` says for a stop by signal: the launcher ends every normal run by
        SIGINT to the recorder after handing it the verdict, so a signal after a verdict of a
        complete run is the run's normal end, not an interruption."""
        verdict = self.launcher_verdict
        if verdict is None:
            return signal_name
        if any(event.cause == "run_incomplete" for event in verdict.events):
            return f"run cut short (stopped by the launcher with {signal_name} after its verdict)"
        return f"run finished (stopped by the launcher with {signal_name} after its verdict)"

    def final_verdict(self) -> Any:
        """The verdict the bag keeps: the launcher's with the recorder's counts, judged by the same
        policy;
        without a launcher (``tirebench record``), the recorder's counts alone, and it says so."""
        from tirebench_bringup.verdict import RunEvent, judge, rejudge

        events = self.reception_events()
        plant = self.counts.topics.get(self._resolve(topic_names.PLANT_STATE))
        if self.closed_by == "lifeline lost":
            # The launcher is gone before it could judge: the run was cut short.
            events.append(
                RunEvent(
                    "run_incomplete",
                    plant.last_step if plant is not None else None,
                    detail="the launcher's lifeline was lost",
                )
            )
        if self.launcher_verdict is not None:
            return rejudge(self.launcher_verdict, events, source="launcher + recorder counts")
        last = (
            self.done_step
            if self.done_step is not None
            else (plant.last_step if plant is not None else None)
        )
        steps = (
            (last - plant.first_step + 1)
            if plant is not None and plant.first_step is not None and last is not None
            else 0
        )
        return judge(
            events + self.collector.events(),
            steps,
            source="recorder only (no launcher verdict): the recorded states and reception counts",
        )

    def close(self) -> None:
        changes = self.parameter_change_lines()
        self.writer.set_custom_data(
            "tirebench.parameter_changes", yaml.safe_dump(changes, width=1 << 16)
        )
        for line in changes:
            self.node.get_logger().info(f"parameter change recorded: {line}")
        verdict = self.final_verdict()
        if self.writer.failure is None:
            try:
                self._write_verdict(verdict)
            except BagWriteError as error:
                self.node.get_logger().error(f"recorder: {error}")
                self.closed_by = "write error"
        if (
            self.writer.failure is not None
        ):  # at least metadata.yaml keeps it (the writer's reserve)
            for key, value in verdict.to_custom_data().items():
                self.writer.set_custom_data(key, value)
        record = self.counts.to_record()
        if self.writer.failure is None:
            try:
                self.writer.add_file_metadata(
                    PARAMETER_CHANGES_RECORD, {"changes": yaml.safe_dump(changes)}
                )
                self.writer.add_file_metadata(COUNTS_RECORD, record)
            except BagWriteError as error:
                self.node.get_logger().error(f"recorder: {error}")
                self.closed_by = "write error"
        for key, value in to_custom_data(record).items():
            self.writer.set_custom_data(key, value)
        self.writer.set_custom_data("tirebench.closed_by", self.closed_by)
        info = self.writer.close()
        if self.writer.failure is not None:
            written = (Path(self.settings.output) / "metadata.yaml").exists()
            self.node.get_logger().error(
                f"recorder: the bag {self.settings.output} is incomplete ({self.writer.failure}); "
                f"{self.counts.received} messages were received, "
                + (
                    "metadata.yaml written with tirebench.write_error"
                    if written
                    else "metadata.yaml could not be written either"
                )
            )
            return
        self.node.get_logger().info(
            f"closed bag {self.settings.output}: {info.message_count} messages, "
            f"{self.counts.missed} missed by step number ({self.closed_by})"
        )


def _overrides(args: argparse.Namespace) -> list[tuple[str, Any]]:
    pairs: list[tuple[str, Any]] = []
    # node parameter <- command-line destination (the flags' names: tirebench_model.cli_flags)
    for name, dest in (
        ("output", "out"),
        ("compression", "compression"),
        ("parameter_set", "params"),
        ("controller", "controller"),
        ("gains", "gains"),
        ("maneuver", "maneuver"),
    ):
        if getattr(args, dest) is not None:
            pairs.append((name, getattr(args, dest)))
    for name in ("topics", "exclude_topics"):
        if getattr(args, name):
            pairs.append((name, list(getattr(args, name))))
    if args.note:
        pairs.append(("notes", list(args.note)))
    if args.all_topics:
        pairs.append(("all_topics", True))
    if args.stop_on_done:
        pairs.append(("stop_on_done", True))
    for name in ("chunk_size", "max_bag_size", "history_depth"):
        if getattr(args, name) is not None:
            pairs.append((name, int(getattr(args, name))))
    for name in ("flush_period", "max_bag_duration", "done_grace"):
        if getattr(args, name) is not None:
            pairs.append((name, float(getattr(args, name))))
    return pairs


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tirebench record",
        description="Record tirebench topics into a rosbag2-layout MCAP bag (see recorder_node's "
        "docs). "
        "ROS arguments may follow --ros-args.",
    )
    add_out_option(parser, help="bag directory to create", deprecated=DEPRECATED_OUT)
    parser.add_argument(
        "--topics",
        nargs="+",
        help="topics to record (default: the tirebench topics, /clock, /diagnostics)",
    )
    parser.add_argument("-a", "--all-topics", action="store_true", help="record every topic")
    parser.add_argument(
        "--exclude-topics", nargs="+", help="with --all-topics: topics to leave out"
    )
    parser.add_argument("--compression", choices=COMPRESSIONS)
    parser.add_argument("--chunk-size", type=int, help="uncompressed bytes per chunk")
    parser.add_argument("--flush-period", type=float, help="close a chunk at least this often [s]")
    parser.add_argument("--max-bag-duration", type=float, help="split files after this long [s]")
    parser.add_argument("--max-bag-size", type=int, help="split files at this size [bytes]")
    parser.add_argument("--history-depth", type=int, help="0 = KEEP_ALL (default), N = KEEP_LAST N")
    parser.add_argument(
        "--stop-on-done", action="store_true", help="exit after the maneuver's last sample"
    )
    parser.add_argument(
        "--done-grace", type=float, help="with --stop-on-done: wait at most this long [s]"
    )
    add_params_option(
        parser,
        default=None,
        help="bench parameter set (name or file)",
        deprecated=("--parameter-set",),
    )
    parser.add_argument("--controller", help="controller type, for the run metadata")
    parser.add_argument("--gains", help="controller gains as a YAML mapping")
    parser.add_argument("--maneuver", help="maneuver, for the run metadata")
    parser.add_argument(
        "--note",
        action="append",
        metavar="KEY=VALUE",
        help="free-form note (tire=..., surface=..., operator=...); repeatable",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    ros_args: list[str] = []
    if "--ros-args" in args_list:
        index = args_list.index("--ros-args")
        args_list, ros_args = args_list[:index], args_list[index:]
    ros_args = _quote_parameters(ros_args)
    args = build_parser().parse_args(args_list)
    process = _RecorderProcess(args)
    return node_runtime.run_node(
        "recorder_node",
        ["recorder_node", *ros_args],
        process.make_node,
        process.subscriptions,
        process.loop,
        process.close,
        start=process.open,
        startup_errors=process.startup_errors(),
    )


class _RecorderProcess:
    """The recorder on the node runtime (:func:`tirebench_node.node_runtime.run_node`):
    the bag opens once the settings and the lifeline are good, records until the maneuver
    is done, a signal or the lifeline ends it, and is closed on every way out — the bag
    says which (``closed_by``)."""

    def __init__(self, args: argparse.Namespace) -> None:
        from rclpy.parameter import Parameter

        self.overrides = [Parameter(name, value=value) for name, value in _overrides(args)]
        self.settings: RecorderSettings | None = None
        self.recorder: Recorder | None = None

    @staticmethod
    def startup_errors() -> list[tuple[type[Exception], int]]:
        from rclpy.exceptions import ParameterException

        # A bag that cannot be written is its own exit status; a bad setting or bag path is 2.
        return [
            (BagWriteError, EXIT_WRITE_FAILED),
            (ValueError, 2),
            (BagError, 2),
            (ParameterException, 2),
        ]

    def make_node(self) -> Node:
        node = Node(
            NODE_NAME,
            namespace=NAMESPACE,
            parameter_overrides=self.overrides,
            automatically_declare_parameters_from_overrides=False,
        )
        self.settings = declare_settings(node)
        problems = self.settings.problems()
        if problems:
            raise ValueError("; ".join(problems))
        return node

    def open(self, node: Node) -> None:
        assert self.settings is not None
        self.recorder = Recorder(node, self.settings)
        node.create_timer(0.1, self.recorder.discover)

    def subscriptions(self, _node: Node) -> list[Subscription]:
        assert self.recorder is not None
        return self.recorder.subscriptions

    def loop(self, node: Node, waiter: MessageWaiter) -> int | None:
        from rclpy.exceptions import ParameterException

        recorder = self.recorder
        assert recorder is not None
        try:
            while node_runtime.running():
                recorder.take_messages()
                waiter.watch(recorder.subscriptions)
                waiter.wait(0.05)
                recorder.tick()
                if recorder.finished():
                    recorder.closed_by = "maneuver done"
                    return None
            if (signal_name := node_runtime.stop_signal()) is not None:
                recorder.closed_by = recorder.stop_reason(signal_name)
                _drain(waiter, recorder)
            elif node_runtime.lifeline_lost():
                run = node_runtime.lifeline_run()
                recorder.closed_by = "lifeline lost"
                node.get_logger().error(
                    f"lifeline of launcher run {run or 0:016x} lost: closing the bag"
                )
                _drain(waiter, recorder, limit=0.3)
                return 1
        except BagWriteError as error:
            node.get_logger().error(f"recorder: {error}")
            recorder.closed_by = "write error"
            return EXIT_WRITE_FAILED
        except (ValueError, BagError, ParameterException) as error:
            node.get_logger().error(f"recorder: {error}")
            return 2
        return None

    def close(self, _node: Node) -> None:
        if self.recorder is not None:
            self.recorder.close()


def _quote_parameters(ros_args: list[str]) -> list[str]:
    """Make ``-p name:=value`` rules rcl can parse: rcl reads the value as YAML and refuses an
    empty one or one that reads as a mapping (``notes:=tirebench demo: simulated bench``); such a
    value is passed on as a quoted YAML string instead, which is what its writer meant."""
    out = list(ros_args)
    for index in range(1, len(out)):
        if out[index - 1] not in ("-p", "--param") or ":=" not in out[index]:
            continue
        name, _, value = out[index].partition(":=")
        try:
            parsed = yaml.safe_load(value) if value else None
            ok = bool(value) and not isinstance(parsed, dict)
        except yaml.YAMLError:
            ok = False
        if not ok:
            out[index] = name + ":=" + "'" + value.replace("'", "''") + "'"
    return out


def _drain(
    waiter: MessageWaiter, recorder: Recorder, quiet: float = 0.05, limit: float = 2.0
) -> None:
    """Take what is already queued: a stop signal must not cut off samples DDS has delivered.

    Stops once ``quiet`` seconds pass without a message, or after ``limit``
    seconds if publishers are still streaming (a stop means stop).
    """
    deadline = time.monotonic() + limit
    last_count, last_change = recorder.writer.message_count, time.monotonic()
    while time.monotonic() < deadline:
        recorder.take_messages()
        waiter.wait(quiet / 2)
        now = time.monotonic()
        if recorder.writer.message_count != last_count:
            last_count, last_change = recorder.writer.message_count, now
        elif now - last_change >= quiet:
            return


if __name__ == "__main__":
    sys.exit(main())
