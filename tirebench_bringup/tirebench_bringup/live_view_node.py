"""The live view: the running bench in Foxglove, through the Foxglove SDK's WebSocket server.

Run as a node (``tirebench launch --live [HOST:]PORT`` starts it for you)::

    live_view_node --ros-args -p port:=8765 [-p host:=127.0.0.1] [-p rate:=50.0]

then, in the Foxglove app: *Open connection* → *Foxglove WebSocket* →
``ws://127.0.0.1:8765``, and import the shipped layout
(``share/tirebench_bringup/layouts/tirebench_live.json``; README, "Watching a
run live").  Node name ``/tirebench/live_view``.

Parameters:
    host (str, 127.0.0.1): address to listen on; loopback by default, so
        only viewers on this machine can connect.
    port (int, 8765): TCP port; 0 = any free port (the log line says which).
    rate (float, 0 Hz): per-topic decimation by the messages' bench time
        (:mod:`tirebench_bringup.live_server`); 0 = every message.
    topics (str[]): topics to serve; default plant_state, reference,
        motor_command, controller_state, /diagnostics (relative names resolve
        in the node's namespace).  Types are known for these and /clock;
        any other topic is served once a publisher shows its type.
    backlog (int, 1024): messages queued per viewer before its oldest is
        dropped (the SDK's outbox).
    queue_depth (int, 1000): DDS history per topic (KEEP_LAST) between two takes.
    poll_period (float, 0.02 s): how often queued messages are taken (a
        viewer needs no more than a display frame rate; one wake-up per poll
        instead of one per message keeps this node's CPU off the bench's).

How it takes messages — the recorder's way: raw CDR bytes
(``raw=True`` subscriptions in a :class:`~tirebench_node.node_runtime.ManualTakeGroup`)
taken by hand after waiting on one reused wait set
(:class:`~tirebench_node.node_runtime.MessageWaiter`), passed to the server
unchanged.  Unlike the recorder, it subscribes **best effort**: the bench's
RELIABLE, KEEP_ALL publishers never wait for this reader, so neither the live
view nor a viewer behind it can slow a lockstep run.  What falls behind is
dropped and counted instead: by DDS if this node does not take in time (step
gaps: ``missed``), by the SDK if a viewer does not read in time (``viewer
outbox full`` notices).

Reports: ``/diagnostics`` at 1 Hz (status ``tirebench: live_view``: url,
viewers, received, served, decimated, unwatched, missed, viewer_overflows),
and the same counts logged at exit (``live view summary: ...``).  Viewer
subscriptions are logged as they happen (``viewer N subscribed to TOPIC``):
``tirebench launch --live-wait`` waits for such a line before it starts a run.
"""

from __future__ import annotations

import resource
import sys
import time

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from tirebench_bag import DefinitionNotFound, full_definition_text, message_class
from tirebench_bringup.live_options import check_rate
from tirebench_bringup.live_server import LiveServer, LiveTopic
from tirebench_bringup.support_node_tables import (
    LIVE_BACKLOG,
    LIVE_HOST,
    LIVE_POLL_PERIOD,
    LIVE_PORT,
    LIVE_QUEUE_DEPTH,
    LIVE_RATE,
    LIVE_TOPICS,
)
from tirebench_node import diagnostics, node_runtime, topic_names, topics
from tirebench_node.diagnostics import DiagnosticsPublisher, diagnostic_status
from tirebench_node.node_parameters import declare_parameter
from tirebench_node.node_runtime import ManualTakeGroup, MessageWaiter

NODE_NAME = "live_view"
DIAGNOSTIC_NAME = "tirebench: live_view"
SERVING_LINE = "live view serving"  # the launcher reads the URL off this log line
SUMMARY_LINE = "live view summary:"


class LiveViewNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME, namespace=topics.NAMESPACE)
        # Declared from the table the launcher checks a launch with (support_node_tables): a
        # value out of its range stops the node with the key, the value and the range.
        host = declare_parameter(self, LIVE_HOST)
        port = declare_parameter(self, LIVE_PORT)
        rate = check_rate(declare_parameter(self, LIVE_RATE))
        backlog = declare_parameter(self, LIVE_BACKLOG)
        depth = declare_parameter(self, LIVE_QUEUE_DEPTH)
        self.poll_period = declare_parameter(self, LIVE_POLL_PERIOD)
        wanted = [t for t in declare_parameter(self, LIVE_TOPICS) if t]
        self.qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=depth,
            reliability=ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.VOLATILE,
        )
        self.server = LiveServer(host, port, rate=rate, backlog=backlog)
        self.hand_taken = ManualTakeGroup()
        self.served: list[tuple[Subscription, LiveTopic]] = []  # (subscription, live topic)
        self.pending = [self._resolve(t) for t in wanted]  # not subscribed yet (type unknown)
        self.known = {
            topics.CLOCK: topic_names.CLOCK_TYPE,
            topics.DIAGNOSTICS: topic_names.DIAGNOSTICS_TYPE,
            **{self._resolve(t): type_name for t, type_name in topics.TOPIC_TYPES.items()},
        }
        self.diagnostics = DiagnosticsPublisher(self)
        self.discover()
        self.create_timer(1.0, self.report)
        self.get_logger().info(
            f"{SERVING_LINE} {self.server.url} (rate "
            f"{'full' if not rate else f'{rate:g} Hz'}, topics "
            f"{', '.join(t.name for _, t in self.served) or 'none yet'})"
        )

    def _resolve(self, topic: str) -> str:
        return topic if topic.startswith("/") else f"{self.get_namespace().rstrip('/')}/{topic}"

    def discover(self) -> None:
        """Subscribe the wanted topics whose type is known (now) or shown by a publisher (later)."""
        if not self.pending:
            return
        graph = dict(self.get_topic_names_and_types())
        for name in list(self.pending):
            type_name = self.known.get(name) or (graph[name][0] if graph.get(name) else None)
            if type_name is None:
                continue
            self.pending.remove(name)
            try:
                message_type = message_class(type_name)
                definition = full_definition_text(type_name)
            except (ImportError, AttributeError, DefinitionNotFound, ValueError) as error:
                self.get_logger().error(
                    f"not serving {name}: type {type_name} is not available here ({error})"
                )
                continue
            live = self.server.add_topic(name, type_name, definition)
            subscription = self.create_subscription(
                message_type,
                name,
                lambda _m: None,
                self.qos,
                raw=True,
                callback_group=self.hand_taken,
            )
            self.served.append((subscription, live))

    @property
    def subscriptions_to_watch(self) -> list[Subscription]:
        return [subscription for subscription, _ in self.served]

    def take_messages(self) -> int:
        """Hand every queued message to the server (raw bytes, unchanged)."""
        taken = 0
        for subscription, live in self.served:
            while (data := MessageWaiter.take(subscription)) is not None:
                live.offer(data)
                taken += 1
        return taken

    def report(self) -> None:
        """1 Hz: viewer events to the log, counts to /diagnostics, late topics subscribed."""
        for event in self.server.listener.take_events():
            self.get_logger().info(event)
        self.discover()
        totals = self.server.totals()
        lost = totals["missed"] or totals["viewer_overflows"]
        status = diagnostic_status(
            level=diagnostics.WARN if lost else diagnostics.OK,
            name=DIAGNOSTIC_NAME,
            message=self.server.summary(),
            hardware_id="live_view",
            values={"url": self.server.url, "viewers": self.server.viewers(), **totals},
        )
        self.diagnostics.publish(status)

    def close(self) -> None:
        for event in self.server.listener.take_events():
            self.get_logger().info(event)
        usage = resource.getrusage(
            resource.RUSAGE_SELF
        )  # this process: the node and the SDK's threads
        self.get_logger().info(
            f"{SUMMARY_LINE} {self.server.summary()}; live view process CPU "
            f"{usage.ru_utime + usage.ru_stime:.2f} s"
        )
        for _, live in self.served:
            self.get_logger().info(
                f"  {live.name}: " + ", ".join(f"{k} {v}" for k, v in live.counts.as_dict().items())
            )
        self.server.stop()


def run(node: LiveViewNode, waiter: MessageWaiter) -> None:
    while node_runtime.running():
        node.take_messages()
        waiter.watch(node.subscriptions_to_watch)
        taken_at = time.monotonic()
        waiter.wait(1.0)  # until a message is ready (or a signal, or the executor's turn)
        # Then let the rest of the poll period's messages pile up in DDS and take them in one batch.
        rest = taken_at + node.poll_period - time.monotonic()
        if rest > 0:
            time.sleep(rest)


def main(argv: list[str] | None = None) -> int:
    return node_runtime.run_node(
        "live_view_node",
        argv,
        LiveViewNode,
        lambda node: node.subscriptions_to_watch,
        run,
        on_stop=LiveViewNode.close,
    )


if __name__ == "__main__":
    sys.exit(main())
