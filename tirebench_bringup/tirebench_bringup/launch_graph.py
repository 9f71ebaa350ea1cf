"""The launcher on its ROS graph: the domain, the heartbeat, one run per domain, the graph up.

- :meth:`LaunchGraph.prepare_environment`: the ROS_DOMAIN_ID of the
  environment if set, else one claimed for this launch
  (:mod:`tirebench_bringup.ros_environment`); discovery on loopback only
  unless the bench spans hosts of its own subnet.  This process joins the
  graph too (it observes it).
- :meth:`LaunchGraph.claim_domain`: the graph observer, the run's heartbeat
  on the lifeline topic and the scout that refuses another run on the domain
  (:mod:`tirebench_bringup.run_guard`).
- :meth:`LaunchGraph.wait_for_endpoints` and :meth:`LaunchGraph.call`: the
  graph's topics and services, with the nodes' processes checked while waiting.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

from tirebench_bringup.graph import GraphObserver, ResponseT, ServiceType
from tirebench_bringup.launch_config import LaunchConfig
from tirebench_bringup.launch_errors import EXIT_NODE_FAILED, EXIT_USAGE, LaunchError
from tirebench_bringup.ros_environment import (
    DomainClaim,
    check_loopback_only,
    claim_domain_id,
    ros_environment,
)
from tirebench_bringup.run_guard import Heartbeat, RunScout, run_hex
from tirebench_node import topics


class LaunchGraph:
    """The launcher's place on the ROS graph of one launch (module docstring).

    Args:
        config: the launch.
        run_id: the run's id (the heartbeat's, and this node's name).
        check: raises :class:`LaunchError` when a node has exited; called while waiting.
    """

    def __init__(self, config: LaunchConfig, run_id: int, check: Callable[[], None]) -> None:
        self.config = config
        self.run_id = run_id
        self.check = check
        self.claim: DomainClaim | None = None
        self.env: dict[str, str] = {}  # the nodes' environment
        self.observer: GraphObserver | None = None
        self.heartbeat: Heartbeat | None = None
        self.scout: RunScout | None = None

    @property
    def observed(self) -> GraphObserver:
        """The graph observer (made by :meth:`claim_domain`, which every later phase follows)."""
        if self.observer is None:
            raise RuntimeError("the launcher has no graph observer: claim_domain() first")
        return self.observer

    def spin(self, seconds: float) -> None:
        self.observed.spin(seconds)

    # -- set-up ------------------------------------------------------------
    def prepare_environment(self) -> int:
        """The nodes' environment (:attr:`env`), joined by this process too; the domain id."""
        if self.config.attach and not os.environ.get("ROS_DOMAIN_ID"):
            raise LaunchError(
                "--attach needs the nodes' ROS_DOMAIN_ID in the environment "
                "(source tools/env.sh in every shell)",
                EXIT_USAGE,
            )
        if os.environ.get("ROS_DOMAIN_ID"):
            domain_id = int(os.environ["ROS_DOMAIN_ID"])
        else:
            self.claim = claim_domain_id()
            domain_id = self.claim.domain_id
        try:
            self.env = ros_environment(
                domain_id,
                discovery_range=self.config.discovery_range,
                static_peers=self.config.static_peers,
            )
        except ValueError as error:
            raise LaunchError(f"--static-peers: {error}", EXIT_USAGE) from None
        if self.config.discovery_range == "localhost":
            check_loopback_only(self.env)
        # This process observes the graph, so it joins it too.
        for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS"):
            if key in self.env:
                os.environ[key] = self.env[key]
            else:
                os.environ.pop(key, None)
        return domain_id

    def claim_domain(self) -> None:
        """Start the heartbeat; refuse (exit 2) if another run is heard on the domain."""
        self.observer = GraphObserver(f"tirebench_launcher_{run_hex(self.run_id)}")
        self.heartbeat = Heartbeat(self.observer.node, self.run_id)
        self.scout = RunScout(self.observer.node, self.run_id)
        self.refuse_other_runs(self.config.domain_check, graph_grace=3.0)

    def refuse_other_runs(self, listen: float, graph_grace: float = 0.0) -> None:
        if self.scout is None:
            raise RuntimeError("the launcher has no run scout: claim_domain() first")
        found = self.scout.listen(
            self.observed.spin,
            listen,
            allow_hand_started=self.config.attach,
            graph_grace=graph_grace,
        )
        if found:
            advice = (
                "stop it, or use another ROS_DOMAIN_ID"
                if self.config.attach
                else "stop it, use another ROS_DOMAIN_ID, or --attach to run on nodes started by "
                "hand"
            )
            raise LaunchError(
                f"another tirebench run is on ROS_DOMAIN_ID="
                f"{os.environ.get('ROS_DOMAIN_ID')}: {found.describe()}; {advice}",
                EXIT_USAGE,
            )

    # -- the graph up --------------------------------------------------------
    def wait_for_endpoints(self) -> dict[str, tuple[int, int]]:
        """Wait until every bench topic has its publishers and subscribers; those counts.

        Raises:
            LaunchError: a node exited, or the graph is not up within ``graph_timeout``.
        """
        ns = "/" + topics.NAMESPACE + "/"
        others = (
            (1 if self.config.record else 0)
            + (1 if self.config.live else 0)
            + self.config.extra_subscribers
        )
        expected = {  # topic -> (publishers, subscribers other than this launcher)
            ns + topics.PLANT_STATE: (1, 1 + others),
            ns + topics.REFERENCE: (1, 1 + others),
            ns + topics.MOTOR_COMMAND: (1, 1 + others),
            ns + topics.CONTROLLER_STATE: (1, others),
        }
        deadline = time.monotonic() + self.config.graph_timeout
        for topic, (publishers, subscribers) in expected.items():
            while not self.observed.wait_for_endpoints(topic, publishers, subscribers, timeout=0.5):
                self.check()
                if time.monotonic() > deadline:
                    raise LaunchError(
                        f"graph not up after {self.config.graph_timeout} s: {topic} has "
                        f"{len(self.observed.publishers(topic))} publishers / "
                        f"{len(self.observed.subscribers(topic))} subscribers, expected "
                        f"{publishers} / {subscribers}",
                        EXIT_NODE_FAILED,
                    )
        return expected

    def call(
        self,
        service_type: ServiceType[ResponseT],
        name: str,
        request: object,
        timeout: float = 10.0,
        resend_after: float | None = None,
    ) -> ResponseT:
        """Call service ``name`` once (an idempotent one: ``resend_after``,
        :meth:`GraphObserver.call_once`); the nodes' processes are checked while it waits.

        Raises:
            LaunchError: a node exited, or the service is not available or did not answer
                within ``timeout`` seconds.
        """
        try:
            return self.observed.call_once(
                service_type, name, request, timeout, self.check, resend_after
            )
        except TimeoutError as error:
            raise LaunchError(str(error), EXIT_NODE_FAILED) from None

    # -- tear-down -----------------------------------------------------------
    def stop_heartbeat(self) -> None:
        if self.heartbeat is not None:
            self.heartbeat.stop()
            self.heartbeat = None

    def close_observer(self) -> None:
        if self.observer is not None:
            self.observer.close()
            self.observer = None

    def release_domain(self) -> None:
        if self.claim is not None:
            self.claim.release()
