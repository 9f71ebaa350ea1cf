"""Readiness by events: a node logs how many publishers each of its input subscriptions matched.

DDS discovery is per participant: that one process sees a publisher and a
subscription on the graph, or that the publisher has matched the
subscription (writer side), does not mean the subscription has matched the
publisher (reader side).  A VOLATILE sample that reaches a reader before the
reader knows its writer is lost — the first references of a maneuver, the
first states of a replay.  A node's own count is the reader side; it logs
``<topic>: N publisher(s) matched`` at every change, the line the recorder
logs for its topics, so a tool or a test starting the bench by hand waits for
it instead of a fixed pause (the launcher waits for its nodes' lines before a
run starts).
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from rclpy.node import Node
from rclpy.subscription import Subscription

#: How often the counts are read [s]: rcl answers from the subscription's own state, no graph
#: query, so this costs a few microseconds a period.
POLL_PERIOD = 0.1


def matched_line(topic: str, matched: int) -> str:
    """The readiness line of one reader: ``<topic>: N publisher(s) matched``."""
    return f"{topic}: {matched} publisher(s) matched"


def matched_count(log_text: str, topic: str) -> int | None:
    """The newest count ``log_text`` gives for ``topic`` (a full name); None before a line."""
    found = re.findall(rf"(?<![\w/]){re.escape(topic)}: (\d+) publisher\(s\) matched", log_text)
    return int(found[-1]) if found else None


class MatchedPublishersLog:
    """Logs each change in the number of publishers ``subscriptions`` have matched."""

    def __init__(
        self, node: Node, subscriptions: Sequence[Subscription], period: float = POLL_PERIOD
    ) -> None:
        self._node = node
        self._matched = {subscription: 0 for subscription in subscriptions}
        self._timer = node.create_timer(period, self.poll)

    def poll(self) -> None:
        for subscription, before in self._matched.items():
            matched = subscription.get_publisher_count()
            if matched != before:
                self._matched[subscription] = matched
                self._node.get_logger().info(matched_line(subscription.topic_name, matched))
