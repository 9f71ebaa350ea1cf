"""One recorded topic: its place in the bag, the fields the recorder reads, its subscription.

A topic is subscribed before it is in the bag when its type is known (the
tirebench topics, ``/clock``, ``/diagnostics``: subscribed at start, before
anything is published) and enters the bag with its first message, with the QoS
and type hash its publishers offer then.  Other topics are subscribed once a
publisher shows their type, with the QoS those publishers offer
(:func:`subscription_qos`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.topic_endpoint_info import TopicEndpointInfo

from tirebench_bag import FieldReader, normalize_type_name, parse_schema, step_reader
from tirebench_bag.run_metadata import run_id_reader
from tirebench_bringup.recording.stamps import stamp_reader
from tirebench_node import topic_names

REFERENCE_TYPE = topic_names.TOPIC_TYPES[topic_names.REFERENCE]
PLANT_STATE_TYPE = topic_names.TOPIC_TYPES[topic_names.PLANT_STATE]
PARAMETER_EVENT_TYPE = "rcl_interfaces/msg/ParameterEvent"


class RecordedTopic:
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
        self.subscription: Subscription | None = None
        self.matched = 0
        self.record: Callable[[bytes], None] | None = None
        self.events: Callable[[bytes], None] | None = None  # feeds the recorder's own verdict

    def read_fields(self) -> None:
        """Set up the readers of its header stamp, step, run and (a Reference) ``done``."""
        type_name, definition = self.type_name, self.definition
        if normalize_type_name(type_name) == REFERENCE_TYPE:
            self.done = FieldReader(
                parse_schema(type_name, definition), type_name, ("step", "done")
            )
        self.stamp = stamp_reader(type_name, definition)
        self.step = step_reader(type_name, definition)
        self.run = run_id_reader(type_name, definition)

    @property
    def is_plant_state(self) -> bool:
        """The plant's state: it names the run and sets the bench's step grid."""
        return normalize_type_name(self.type_name) == PLANT_STATE_TYPE

    @property
    def is_parameter_changes(self) -> bool:
        """The nodes' announcements of accepted parameter changes."""
        return self.type_name == PARAMETER_EVENT_TYPE and self.name.endswith("/parameter_changes")


def subscription_qos(
    publishers: Sequence[TopicEndpointInfo], history_depth: int
) -> tuple[QoSProfile, bool]:
    """(QoS, reliable) to subscribe with: RELIABLE unless a publisher is best effort,
    TRANSIENT_LOCAL if every publisher is (as rosbag2 adapts); no publisher yet (a known
    type) is the bench's RELIABLE, VOLATILE.  History: KEEP_ALL, or KEEP_LAST
    ``history_depth`` when it is > 0."""
    offered = [p.qos_profile for p in publishers]
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = bool(offered) and all(
        q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered
    )
    depth = history_depth
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST if depth > 0 else HistoryPolicy.KEEP_ALL,
        depth=depth if depth > 0 else 1000,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )
    return qos, reliable
