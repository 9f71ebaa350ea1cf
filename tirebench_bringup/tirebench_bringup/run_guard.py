"""The launcher's side of the run identity: a run id, the heartbeat its nodes live on, one run per
domain.

- :func:`new_run_id`: a random nonzero 64-bit id per launch (``secrets``),
  written as 16 lowercase hex digits (the form in the bag's ``run_id``, the
  nodes' ``lifeline`` parameter and every message here).
- :class:`Heartbeat`: a thread that publishes the run id on
  ``/tirebench/lifeline`` every ``LIFELINE_PERIOD`` (0.1 s).  Every node the
  launcher starts watches it (:class:`tirebench_node.node_runtime.Lifeline`)
  and stops when it has been missing for ``lifeline_timeout`` (0.75 s): however
  the launcher ends — SIGKILL, SIGHUP, a crash — its nodes are gone within
  2 s.  A thread, so that the beat goes on while the launcher computes (the
  start state) or waits on a service.
- :class:`RunScout`: what else of tirebench lives on this domain.  Live
  nodes say so once a second on ``/diagnostics`` (the status names
  ``tirebench: plant|controller|trajectory``, with the ``lifeline`` they
  watch and the ``run_id`` they run), launchers by their heartbeat.
  Listening rather than listing the graph: a process killed with SIGKILL
  stays in the DDS graph until its lease expires (20 s), but says nothing.
"""

from __future__ import annotations

import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import UInt64

from tirebench_bringup.message_protocols import DiagnosticArrayMessage, LifelineMessage
from tirebench_node.node_runtime import LIFELINE_PERIOD, LIFELINE_TOPIC

BENCH_STATUS_PREFIX = "tirebench: "


def new_run_id() -> int:
    """A random run id, never 0 (0 means "no run")."""
    while True:
        value = secrets.randbits(64)
        if value:
            return value


def run_hex(run_id: int) -> str:
    return f"{run_id:016x}"


class Heartbeat:
    """Publish ``run_id`` on the lifeline topic from a thread until :meth:`stop`."""

    def __init__(self, node: Node, run_id: int, period: float = LIFELINE_PERIOD) -> None:
        self._publisher = node.create_publisher(
            UInt64, LIFELINE_TOPIC, QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        )
        self._message = UInt64(data=run_id)
        self._period = period
        self._stopped = threading.Event()
        self._thread = threading.Thread(target=self._beat, name="lifeline", daemon=True)
        self._thread.start()

    def _beat(self) -> None:
        while not self._stopped.is_set():
            try:
                self._publisher.publish(self._message)
            except Exception:  # noqa: BLE001 (the context is going down: the beat ends)
                return
            self._stopped.wait(self._period)

    def stop(self) -> None:
        self._stopped.set()
        self._thread.join(timeout=1.0)


@dataclass
class Sighting:
    """Something of another tirebench run seen on the domain."""

    runs: set[str] = field(default_factory=set)  # run ids of launchers heard
    nodes: dict[str, str] = field(default_factory=dict)  # "plant" -> "lifeline X, run Y"

    def __bool__(self) -> bool:
        return bool(self.runs or self.nodes)

    def describe(self) -> str:
        parts = [f"run {run} (its launcher's heartbeat)" for run in sorted(self.runs)]
        parts += [f"node {name} ({what})" for name, what in sorted(self.nodes.items())]
        return "; ".join(parts)


class RunScout:
    """Listen to the lifeline topic and /diagnostics for other runs' launchers and nodes.

    Args:
        node: the launcher's rclpy node (its executor is spun by the caller).
        own_run: this launch's run id (its own nodes are not "other").
    """

    def __init__(self, node: Node, own_run: int) -> None:
        self.node = node
        self.own = run_hex(own_run)
        self.launchers: set[str] = set()
        self.nodes: dict[str, tuple[str, str]] = {}  # name -> (lifeline, run_id)
        self._subscriptions = [
            node.create_subscription(
                UInt64,
                LIFELINE_TOPIC,
                self._on_heartbeat,
                QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT),
            ),
            node.create_subscription(
                DiagnosticArray,
                "/diagnostics",
                self._on_diagnostics,
                QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT),
            ),
        ]

    def _on_heartbeat(self, message: LifelineMessage) -> None:
        hex_id = run_hex(message.data)
        if hex_id != self.own:
            self.launchers.add(hex_id)

    def _on_diagnostics(self, array: DiagnosticArrayMessage) -> None:
        for status in array.status:
            if not status.name.startswith(BENCH_STATUS_PREFIX) or "lifeline" not in {
                kv.key for kv in status.values
            }:
                continue
            values = {kv.key: kv.value for kv in status.values}
            name = status.name[len(BENCH_STATUS_PREFIX) :]
            lifeline = values.get("lifeline", "")
            if lifeline != self.own:
                self.nodes[name] = (lifeline, values.get("run_id", ""))

    def others(self, allow_hand_started: bool = False) -> Sighting:
        """What was heard of other runs; with ``allow_hand_started`` (``--attach``), nodes
        without a lifeline (started by hand) do not count."""
        sighting = Sighting(runs=set(self.launchers))
        for name, (lifeline, run_id) in self.nodes.items():
            if allow_hand_started and not lifeline:
                continue
            who = f"lifeline of run {lifeline}" if lifeline else "started by hand, no lifeline"
            if run_id and set(run_id) != {"0"}:
                who += f", running run {run_id}"
            sighting.nodes[f"/tirebench/{name}"] = who
        return sighting

    def listen(
        self,
        spin: Callable[[float], object],
        seconds: float,
        allow_hand_started: bool = False,
        graph_grace: float = 0.0,
    ) -> Sighting:
        """Spin (``spin(dt)``) up to ``seconds``; return early once another run is heard.

        With ``graph_grace`` > 0 (before this launch has nodes of its own): while the DDS
        graph lists a tirebench node or launcher, listen until ``graph_grace`` seconds after
        it first showed — a live one is heard by then (heartbeats 10 a second, diagnostics
        once a second), one that stays silent is a dead process the graph still lists.
        On a loaded machine discovery alone can take longer than ``seconds``.
        """
        start = time.monotonic()
        deadline = start + seconds
        listed_since: float | None = None
        while time.monotonic() < deadline:
            spin(0.05)
            found = self.others(allow_hand_started)
            if found:
                spin(
                    1.2
                )  # the rest of that run (nodes report once a second), for a complete message
                return self.others(allow_hand_started)
            if graph_grace > 0 and listed_since is None and self.bench_nodes_listed():
                listed_since = time.monotonic()
                deadline = max(deadline, listed_since + graph_grace)
        return self.others(allow_hand_started)

    def bench_nodes_listed(self) -> bool:
        """Whether the graph lists a node of the tirebench namespace or another launcher."""
        own = f"tirebench_launcher_{self.own}"
        return any(
            namespace == "/tirebench" or (name.startswith("tirebench_launcher_") and name != own)
            for name, namespace in self.node.get_node_names_and_namespaces()
        )

    def close(self) -> None:
        for subscription in self._subscriptions:
            self.node.destroy_subscription(subscription)
        self._subscriptions = []
