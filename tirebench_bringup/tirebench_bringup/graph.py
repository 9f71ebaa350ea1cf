"""Look at a running ROS graph: nodes, topics, types, endpoint counts, messages.

The launcher uses this to wait until the graph is up; the introspection
commands (``tirebench graph``) and the tests use it on machines without the
``ros2`` CLI.  A ``GraphObserver`` owns its own rclpy context, node and
executor, so it can live next to other nodes in one process.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Protocol, TypeVar

import rclpy
from rclpy.client import Client
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_system_default
from rclpy.topic_endpoint_info import TopicEndpointInfo

MessageT = TypeVar("MessageT")
ResponseT = TypeVar("ResponseT")
ResponseT_co = TypeVar("ResponseT_co", covariant=True)


class ServiceType(Protocol[ResponseT_co]):
    """A rosidl service class (generated, without types): what matters here is its answer."""

    @property
    def Response(self) -> type[ResponseT_co]: ...  # rosidl's name for its response class


class GraphObserver:
    """A node that watches the graph of the current ROS_DOMAIN_ID."""

    def __init__(self, name: str = "tirebench_graph_observer") -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node(
            name, context=self.context, enable_rosout=False, start_parameter_services=False
        )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._clients: dict[tuple[object, str], Client] = {}

    def close(self) -> None:
        for client in self._clients.values():
            self.node.destroy_client(client)
        self._clients.clear()
        self.executor.shutdown()
        self.node.destroy_node()
        if self.context.ok():
            rclpy.shutdown(context=self.context)

    def __enter__(self) -> GraphObserver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- snapshot queries --------------------------------------------------
    def spin(self, seconds: float) -> None:
        """Process callbacks (and discovery) for ``seconds``."""
        deadline = time.monotonic() + seconds
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return
            self.executor.spin_once(timeout_sec=min(remaining, 0.05))

    def node_names(self) -> list[str]:
        """Fully qualified names of the other nodes in the graph."""
        own = self.node.get_fully_qualified_name()
        names = []
        for name, namespace in self.node.get_node_names_and_namespaces():
            full = namespace.rstrip("/") + "/" + name
            if full != own:
                names.append(full)
        return sorted(names)

    def topic_types(self) -> dict[str, list[str]]:
        return dict(self.node.get_topic_names_and_types())

    def publishers(self, topic: str) -> list[TopicEndpointInfo]:
        return self.node.get_publishers_info_by_topic(topic)

    def subscribers(self, topic: str) -> list[TopicEndpointInfo]:
        return [
            info
            for info in self.node.get_subscriptions_info_by_topic(topic)
            if info.node_name != self.node.get_name()
        ]

    # -- waiting -----------------------------------------------------------
    def wait_for(self, predicate: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while True:
            if predicate():
                return True
            if time.monotonic() >= deadline:
                return False
            self.spin(0.05)

    def wait_for_topic(self, topic: str, type_name: str, timeout: float = 10.0) -> bool:
        """Wait until ``topic`` exists with type ``type_name`` (e.g.
        'tirebench_msgs/msg/PlantState')."""
        return self.wait_for(lambda: type_name in self.topic_types().get(topic, []), timeout)

    def wait_for_endpoints(
        self,
        topic: str,
        publishers: int | None = None,
        subscribers: int | None = None,
        timeout: float = 10.0,
    ) -> bool:
        """Wait until ``topic`` has at least the given publisher/subscriber counts."""

        def ready() -> bool:
            return (publishers is None or len(self.publishers(topic)) >= publishers) and (
                subscribers is None or len(self.subscribers(topic)) >= subscribers
            )

        return self.wait_for(ready, timeout)

    def wait_for_nodes(self, names: list[str], timeout: float = 10.0) -> bool:
        return self.wait_for(lambda: set(names) <= set(self.node_names()), timeout)

    # -- messages ----------------------------------------------------------
    def collect(
        self,
        topic: str,
        msg_type: type[MessageT],
        count: int,
        timeout: float = 10.0,
        qos: QoSProfile | int = qos_profile_system_default,
        until: Callable[[MessageT], bool] | None = None,
    ) -> list[MessageT]:
        """Receive ``count`` messages (or until ``until(msg)`` is true) on ``topic``.

        Returns what arrived before ``timeout``; the caller checks the length.
        """
        received: list[MessageT] = []
        finished = [False]

        def on_message(message: MessageT) -> None:
            if finished[0]:
                return
            received.append(message)
            if len(received) >= count or (until is not None and until(message)):
                finished[0] = True

        subscription = self.node.create_subscription(msg_type, topic, on_message, qos)
        try:
            self.wait_for(lambda: finished[0], timeout)
        finally:
            self.node.destroy_subscription(subscription)
        return received

    # -- services ----------------------------------------------------------
    def call_service(
        self,
        service_type: ServiceType[ResponseT],
        name: str,
        request: object,
        timeout: float = 10.0,
        resend_after: float | None = 3.0,
    ) -> ResponseT:
        """Call service ``name`` and return its response.

        The client is kept for the observer's lifetime, so discovery between
        it and the server happens once.  A response can still be lost on a
        client's first call: Fast DDS reports the client ready when the client
        has matched the server, but the server may not yet have matched the
        client's response reader, and then drops the response ("failed to
        send response (timeout)").  So a request still unanswered after
        ``resend_after`` seconds is sent once more (``None``: never).

        The server may then act twice (the project's ResetBench and
        StartManeuver are not idempotent: a second reset, a restarted
        reference stream), but both happen before this returns: the answer
        returned is the one to the newest request, which the server handles
        after the first.  Only at the deadline, with the newest unanswered,
        is an older answer returned.

        Raises TimeoutError, naming the service, if it is not available within
        ``timeout`` seconds or no request is answered within another ``timeout``.
        """
        key = (service_type, name)
        client = self._clients.get(key)
        if client is None:
            client = self.node.create_client(service_type, name)
            self._clients[key] = client
        if not self.wait_for(client.service_is_ready, timeout):
            raise TimeoutError(f"service {name} not available within {timeout} s")
        deadline = time.monotonic() + timeout
        futures = [client.call_async(request)]
        if resend_after is not None and resend_after < timeout:
            if not self.wait_for(futures[0].done, resend_after):
                futures.append(client.call_async(request))
        newest = futures[-1]
        self.wait_for(newest.done, max(0.0, deadline - time.monotonic()))
        answered = [future for future in futures if future.done()]
        if not answered:
            raise TimeoutError(f"service {name} did not answer within {timeout} s")
        return answered[-1].result()

    def call_once(
        self,
        service_type: ServiceType[ResponseT],
        name: str,
        request: object,
        timeout: float = 10.0,
        while_waiting: Callable[[], object] = lambda: None,
        resend_after: float | None = None,
    ) -> ResponseT:
        """Call service ``name`` once, on a client of its own (destroyed after), and return its
        response.

        ``while_waiting`` runs before each look at the service and its answer; it may raise to
        give up (the launcher checks its nodes' processes there).  ``resend_after``: for an
        idempotent service, a request still unanswered after that many seconds is sent once
        more (a new client's first response can be lost, :meth:`call_service`); the first
        answer to either is returned.

        Raises TimeoutError, naming the service, if it is not available or has not answered
        ``timeout`` seconds after the call began.
        """
        client = self.node.create_client(service_type, name)
        try:
            deadline = time.monotonic() + timeout
            while not client.service_is_ready():
                while_waiting()
                if time.monotonic() > deadline:
                    raise TimeoutError(f"service {name} not available")
                self.spin(0.05)
            futures = [client.call_async(request)]
            resend_at = math.inf if resend_after is None else time.monotonic() + resend_after
            while not (answered := [future for future in futures if future.done()]):
                while_waiting()
                now = time.monotonic()
                if now > deadline:
                    raise TimeoutError(f"service {name} did not answer in {timeout} s")
                if now > resend_at and len(futures) == 1:
                    futures.append(client.call_async(request))
                self.spin(0.02)
            return answered[0].result()
        finally:
            self.node.destroy_client(client)
