"""The launcher's side of the run identity: a run id, the heartbeat its nodes live on, one run per
domain.

- :func:`new_run_id`: a random nonzero 64-bit id per launch (``secrets``),
  written as 16 lowercase hex digits (the form in the bag's ``run_id``, the
  nodes' ``lifeline`` parameter and every message here).
- :class:`Heartbeat`: a thread that publishes the run id on
  ``/tirebench/lifeline`` every ``LIFELINE_PERIOD`` (0.1 s).  Every node the
  launcher starts watches it (:class:`tirebench_node.node_runtime.Lifeline`)
  and stops when it has been missing for ``lifeline_timeout`` (0.75 s; 5 s for
  a node on this host, which watches this process too): however the launcher
  ends — SIGKILL, SIGHUP, a crash — its nodes are gone within 2 s.  A thread,
  so that the beat goes on while the launcher computes (the start state) or
  waits on a service; at SCHED_FIFO ``HEARTBEAT_PRIORITY`` where permitted, so
  that normal tasks on a busy machine do not delay it (bounded: each beat
  blocks for the period, and RLIMIT_RTTIME with the demoter of
  :mod:`tirebench_node.realtime` bounds the rest).
- :class:`RunScout`: this launch's claim on the graph and what else of
  tirebench lives on the domain, judged by the claim rule
  (:mod:`tirebench_bringup.run_claim`).  The claim goes out at once on
  ``/tirebench/run_claim`` (a ``DiagnosticStatus`` named ``tirebench: run
  claim`` with the claim's key/values; reliable, transient-local, so a
  launcher that joins later still gets it); live nodes say once a second on
  ``/diagnostics`` which run they run and whose lifeline they watch (the
  status names ``tirebench: plant|controller|trajectory``); launchers that
  decided to run are heard by their heartbeat.  Listening rather than
  listing the graph: a process killed with SIGKILL stays in the DDS graph
  until its lease expires (20 s), but says nothing.
"""

from __future__ import annotations

import secrets
import threading
import time
from collections.abc import Callable, Iterable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import UInt64

from tirebench_bringup.message_protocols import (
    DiagnosticArrayMessage,
    DiagnosticStatusMessage,
    LifelineMessage,
)
from tirebench_bringup.run_claim import Claim, ClaimLedger, Refusal
from tirebench_node import realtime
from tirebench_node.node_runtime import LIFELINE_PERIOD, LIFELINE_TOPIC

BENCH_STATUS_PREFIX = "tirebench: "
RUN_CLAIM_TOPIC = "/tirebench/run_claim"
RUN_CLAIM_STATUS = "tirebench: run claim"
#: Latched: a launcher that joins the graph later still gets every live launcher's claim.
RUN_CLAIM_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


#: SCHED_FIFO priority of the heartbeat's thread: above every normal task, below the bench's
#: control path (``--rt-priority``, 10) and the launcher's own support priority under fifo.
HEARTBEAT_PRIORITY = 1


def new_run_id() -> int:
    """A random run id, never 0 (0 means "no run")."""
    while True:
        value = secrets.randbits(64)
        if value:
            return value


def run_hex(run_id: int) -> str:
    return f"{run_id:016x}"


class Heartbeat:
    """Publish ``run_id`` on the lifeline topic from a thread until :meth:`stop`.

    ``priority`` > 0: the thread at SCHED_FIFO ``priority`` where permitted; :attr:`notice`
    says why not ('' when it is, or when not asked).
    """

    def __init__(
        self,
        node: Node,
        run_id: int,
        period: float = LIFELINE_PERIOD,
        priority: int = HEARTBEAT_PRIORITY,
    ) -> None:
        self._publisher = node.create_publisher(
            UInt64, LIFELINE_TOPIC, QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        )
        self._message = UInt64(data=run_id)
        self._period = period
        self._stopped = threading.Event()
        self._thread = threading.Thread(target=self._beat, name="lifeline", daemon=True)
        self._thread.start()
        self.native_id = self._thread.native_id or 0  # the thread's id for the kernel
        self.notice = ""
        if priority > 0 and self.native_id:
            problem = realtime.apply_to_thread(self.native_id, "fifo", priority)
            if problem:
                self.notice = f"heartbeat at normal priority: {problem}"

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


class RunScout:
    """This launch's claim on the graph, and what it hears of other runs (module docstring).

    Args:
        node: the launcher's rclpy node (its executor is spun by the caller).
        ledger: what this launch knows of the others (its own claim, ``ledger.own``, is
            published at once; its own nodes are not "other").
        host_claims: read while listening: the claims of launches on this host
            (:meth:`tirebench_bringup.host_claims.HostClaims.others`).
    """

    def __init__(
        self,
        node: Node,
        ledger: ClaimLedger,
        host_claims: Callable[[], Iterable[Claim]] = tuple,
    ) -> None:
        self.node = node
        self.ledger = ledger
        self.own = ledger.own
        self.host_claims = host_claims
        self._claim_publisher = node.create_publisher(
            DiagnosticStatus, RUN_CLAIM_TOPIC, RUN_CLAIM_QOS
        )
        self.announce(self.own)
        self._subscriptions = [
            node.create_subscription(
                DiagnosticStatus,
                RUN_CLAIM_TOPIC,
                self._on_claim,
                QoSProfile(
                    depth=20,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL,
                ),
            ),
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

    def announce(self, claim: Claim) -> None:
        """Publish this launch's claim (latched: the last one is what a newcomer gets)."""
        self.own = claim
        self._claim_publisher.publish(
            DiagnosticStatus(
                name=RUN_CLAIM_STATUS,
                message=f"run {claim.run_hex} claims the namespace",
                values=[KeyValue(key=k, value=v) for k, v in claim.to_values().items()],
            )
        )

    def _on_claim(self, status: DiagnosticStatusMessage) -> None:
        claim = Claim.from_values({kv.key: kv.value for kv in status.values})
        if status.name == RUN_CLAIM_STATUS and claim is not None:
            self.ledger.hear_claim(claim)

    def _on_heartbeat(self, message: LifelineMessage) -> None:
        self.ledger.hear_heartbeat(run_hex(message.data), time.monotonic())

    def _on_diagnostics(self, array: DiagnosticArrayMessage) -> None:
        for status in array.status:
            if not status.name.startswith(BENCH_STATUS_PREFIX) or "lifeline" not in {
                kv.key for kv in status.values
            }:
                continue
            values = {kv.key: kv.value for kv in status.values}
            self.ledger.hear_node(
                status.name[len(BENCH_STATUS_PREFIX) :],
                values.get("lifeline", ""),
                values.get("run_id", ""),
                time.monotonic(),
            )

    def listen(
        self,
        spin: Callable[[float], object],
        seconds: float,
        allow_hand_started: bool = False,
        graph_grace: float = 0.0,
        yield_wait: float = 0.0,
    ) -> Refusal:
        """Spin (``spin(dt)``) at least ``seconds``; what makes this launch refuse (empty:
        nothing), returned as soon as it is known.

        The window grows, each time by a bounded grace, while something is not judged yet: a
        run heard running whose claim has not arrived (:class:`ClaimLedger`); with
        ``graph_grace`` > 0 (before this launch has nodes of its own), a launcher or a
        tirebench node the DDS graph lists but that has not been heard yet (a live one is heard
        within that grace; one that stays silent is a dead process the graph still lists; on a
        loaded machine discovery alone can take longer than ``seconds``); with ``yield_wait``
        > 0 (before this launch resets anything), nodes of a younger run, up to ``yield_wait``
        seconds until their launcher has heard this claim and stopped them.
        """
        start = time.monotonic()
        deadline = start + seconds
        listed_since: float | None = None
        while True:
            spin(0.05)
            for claim in self.host_claims():
                self.ledger.hear_claim(claim)
            now = time.monotonic()
            found = self.ledger.refusal(now, allow_hand_started)
            if found.holder is not None:
                return found
            if found:
                # The rest of that run (nodes report once a second), for a complete message.
                spin(1.2)
                return self.ledger.refusal(time.monotonic(), allow_hand_started)
            deadline = max(deadline, self.ledger.settled_by())
            if graph_grace > 0 and listed_since is None and self.unheard_listed():
                listed_since = now
                deadline = max(deadline, listed_since + graph_grace)
            if yield_wait > 0 and self.ledger.yielding(now):
                deadline = max(deadline, min(start + yield_wait, now + 0.1))
            if now >= deadline:
                return found

    def unheard_listed(self) -> bool:
        """Whether the graph lists a node of the tirebench namespace, or another launcher whose
        claim has not been heard."""
        own = f"tirebench_launcher_{self.own.run_hex}"
        for name, namespace in self.node.get_node_names_and_namespaces():
            if namespace == "/tirebench":
                return True
            run = name.removeprefix("tirebench_launcher_")
            if run != name and name != own and not self.ledger.knows(run):
                return True
        return False

    def close(self) -> None:
        for subscription in self._subscriptions:
            self.node.destroy_subscription(subscription)
        self._subscriptions = []
