"""The parameter tables of a launch's support nodes: the recorder and the live view (no ROS).

Every parameter of both is read-only (read once, when the node starts).  The
nodes declare theirs with these defaults (the recorder's descriptions are
:mod:`tirebench_bringup.recording.settings`' docstring, the live view's
:mod:`tirebench_bringup.live_view_node`'s) and ``tirebench launch`` validates a
launch's ``--set recorder.*`` / ``--set live_view.*`` values with the same
records before anything starts; :func:`recorder_problems` and
:func:`live_view_problems` add what one parameter's range cannot say.
"""

from __future__ import annotations

from collections.abc import Mapping

from tirebench_bag import COMPRESSIONS
from tirebench_bringup.live_options import (
    DEFAULT_BACKLOG,
    DEFAULT_HOST,
    LiveViewError,
    check_rate,
    parse_address,
)
from tirebench_node import topic_names
from tirebench_node.runtime_parameters import RUNTIME_SPECS
from tirebench_params.node_parameter import NodeParameter, ParameterDefault, ParameterTable
from tirebench_params.ranges import Range

DEFAULT_TOPICS = list(topic_names.RECORDED_TOPICS)
DEFAULT_EXCLUDES = ["/rosout", "/parameter_events"]
DEFAULT_GAINS_FROM = "/tirebench/controller"
#: The recorder's parameters whose value may be a string or a list of strings.
FREE_TYPED = ("notes",)


def _count(name: str, default: int, description: str, low: int, high: float) -> NodeParameter[int]:
    return NodeParameter(
        name, default, description, Range(name, "", low=low, high=high, integer=True)
    )


def _seconds(name: str, default: float, description: str) -> NodeParameter[float]:
    return NodeParameter(name, default, description, Range(name, "s", low=0.0, high=1e7))


RECORDER_SPECS: tuple[NodeParameter[ParameterDefault], ...] = (
    NodeParameter("output", "", "bag directory to create (must not exist or be empty)"),
    NodeParameter("topics", DEFAULT_TOPICS, "topics to record"),
    NodeParameter("all_topics", False, "record every topic that appears"),
    NodeParameter("exclude_topics", DEFAULT_EXCLUDES, "with all_topics: topics left out"),
    NodeParameter("compression", "lz4", "chunk compression", COMPRESSIONS),
    _count("chunk_size", 1 << 20, "uncompressed bytes per chunk", 1, 2**31),
    _seconds("flush_period", 1.0, "close the chunk being filled at least this often [s]"),
    _seconds("max_bag_duration", 0.0, "start a new MCAP file after this long [s] (0 = never)"),
    _count("max_bag_size", 0, "start a new MCAP file at this size [bytes] (0 = never)", 0, 2**62),
    _count("history_depth", 0, "0 = KEEP_ALL, N = KEEP_LAST N", 0, 10**7),
    NodeParameter("stop_on_done", False, "close the bag once the done sample is recorded"),
    _seconds("done_grace", 2.0, "see stop_on_done [s]"),
    _count("take_batch", 1000, "messages taken from one subscription per wake-up", 1, 10**7),
    NodeParameter("gains_from", DEFAULT_GAINS_FROM, "the controller node whose gains to read"),
    NodeParameter("parameter_set", "", "bench parameter set name or file"),
    NodeParameter("configuration_file", "", "the run's effective configuration (YAML file)"),
    NodeParameter("parameter_file", "", "the parameter file the nodes were started with"),
    NodeParameter("controller", "", "run metadata: the controller kind"),
    NodeParameter("gains", "", "run metadata: key=value pairs or a YAML mapping"),
    NodeParameter("maneuver", "", "run metadata: the maneuver"),
    NodeParameter("notes", "", "free-form notes: a string or a list of strings"),
    NodeParameter("run_id", "", "the run identity, 16 hex digits"),
)

LIVE_HOST = NodeParameter("host", DEFAULT_HOST, "address to listen on (default loopback)")
LIVE_PORT = _count("port", 8765, "TCP port; 0 = any free port", 0, 65535)
LIVE_RATE = NodeParameter(
    "rate", 0.0, "decimation [Hz]; 0 = full rate", Range("rate", "Hz", 0.0, 1e6)
)
LIVE_BACKLOG = _count("backlog", DEFAULT_BACKLOG, "messages queued per viewer", 1, 10**7)
LIVE_QUEUE_DEPTH = _count("queue_depth", 1000, "DDS history per topic (KEEP_LAST)", 1, 10**7)
LIVE_POLL_PERIOD = NodeParameter(
    "poll_period",
    0.02,
    "take queued messages this often [s]",
    Range("t_poll", "s", low=0.0, high=1.0, low_open=True),
)
LIVE_TOPICS = NodeParameter(
    "topics",
    [
        topic_names.PLANT_STATE,
        topic_names.REFERENCE,
        topic_names.MOTOR_COMMAND,
        topic_names.CONTROLLER_STATE,
        topic_names.DIAGNOSTICS,
    ],
    "topics to serve",
)
LIVE_VIEW_SPECS: tuple[NodeParameter[ParameterDefault], ...] = (
    LIVE_HOST,
    LIVE_PORT,
    LIVE_RATE,
    LIVE_BACKLOG,
    LIVE_QUEUE_DEPTH,
    LIVE_POLL_PERIOD,
    LIVE_TOPICS,
)


def recorder_table() -> ParameterTable:
    return ParameterTable("recorder", RECORDER_SPECS).with_parameters(RUNTIME_SPECS)


def live_view_table() -> ParameterTable:
    return ParameterTable("live_view", LIVE_VIEW_SPECS).with_parameters(RUNTIME_SPECS)


def recorder_problems(values: Mapping[str, object]) -> list[str]:
    """What the recorder refuses that no one range says (``RecorderSettings.problems``)."""
    defaults = {spec.name: spec.default for spec in RECORDER_SPECS}
    given = {**defaults, **values}
    found = []
    size = given["max_bag_size"]
    if isinstance(size, int) and 0 < size <= 1024:
        found.append(f"'max_bag_size' = {size!r}: 0 (no split) or > 1024 bytes")
    if given["all_topics"] is False and not given["topics"]:
        found.append("'topics' is empty and 'all_topics' is false: nothing to record")
    notes = given["notes"]
    if not isinstance(notes, str | list):
        found.append(f"'notes' = {notes!r} must be a string or a list of strings")
    return found


def live_view_problems(values: Mapping[str, object]) -> list[str]:
    """What the live view refuses of its host and rate (:mod:`.live_options`)."""
    found = []
    rate = values.get("rate", 0.0)
    try:
        parse_address(f"{values.get('host', DEFAULT_HOST)}:0")
        if isinstance(rate, int | float):  # the table checks its type
            check_rate(float(rate))
    except LiveViewError as error:
        found.append(str(error))
    return found
