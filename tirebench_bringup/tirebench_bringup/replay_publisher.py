"""Publishing a replay plan (:mod:`tirebench_bringup.replay_plan`) on the ROS graph.

One node ``/tirebench/replay`` with a publisher per planned topic, each with
the QoS its recorded publishers offered (:func:`qos_profile`); the recorded CDR
bytes go out unchanged, on time at the given rate.  A ``stop`` list that a
signal handler fills ends it within :data:`STOP_SLICE` in every state.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable, Mapping

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from tirebench_bag import message_class
from tirebench_bag.qos import QosProfileRecord
from tirebench_bringup.replay_plan import ReplayPlan

STOP_SLICE = 0.05  # [s] longest sleep between looks at the stop flag
EXIT_NO_SUBSCRIBERS = 3
ACK_TIMEOUT = 5.0  # [s] at most this long for every subscriber to acknowledge the last messages


def qos_profile(profiles: list[QosProfileRecord]) -> QoSProfile:
    """The QoS to publish a topic with: its first recorded publisher's reliability and
    durability, its KEEP_LAST depth if it kept the last N, else KEEP_ALL (RELIABLE, VOLATILE
    when nothing was recorded)."""
    if not profiles:
        return QoSProfile(
            history=HistoryPolicy.KEEP_ALL,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
        )
    first = profiles[0]
    keep_last = first["history"] == "keep_last" and first["depth"] > 0
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST if keep_last else HistoryPolicy.KEEP_ALL,
        depth=int(first["depth"]) if keep_last else 1000,
        reliability=(
            ReliabilityPolicy.BEST_EFFORT
            if first["reliability"] == "best_effort"
            else ReliabilityPolicy.RELIABLE
        ),
        durability=(
            DurabilityPolicy.TRANSIENT_LOCAL
            if first["durability"] == "transient_local"
            else DurabilityPolicy.VOLATILE
        ),
    )


def _wait_for_subscribers(
    publishers: dict[str, Publisher],
    plan: ReplayPlan,
    count: int,
    timeout: float,
    stop: list[int],
    log: Callable[[str], object],
) -> int | None:
    """Hold the first message until every publisher but /clock's has ``count`` subscribers;
    None when they came, else the exit status (a signal, or :data:`EXIT_NO_SUBSCRIBERS`)."""
    # /clock is left out: many nodes never subscribe to it.
    awaited = {t: p for t, p in publishers.items() if t != plan.clock_topic} or publishers
    deadline = time.monotonic() + timeout
    while any(p.get_subscription_count() < count for p in awaited.values()):
        if stop:
            return 128 + int(stop[0])
        if time.monotonic() > deadline:
            lacking = [t for t, p in awaited.items() if p.get_subscription_count() < count]
            log(
                f"tirebench replay: no {count} subscriber(s) on "
                f"{', '.join(lacking)} "
                f"after {timeout:g} s"
            )
            return EXIT_NO_SUBSCRIBERS
        time.sleep(0.02)
    return None


def _publish(
    plan: ReplayPlan,
    publishers: dict[str, Publisher],
    rate: float,
    loop: bool,
    stop: list[int],
    live: Mapping[str, Callable[[bytes], object]] | None,
) -> int:
    """Publish the plan's messages on time (once, or until stopped with ``loop``); how many."""
    published = 0
    while True:
        begin = time.monotonic()
        for offset, topic, data in plan.messages:
            if stop:
                break
            due = begin + offset / rate
            # Sleep in short slices: a signal sets ``stop`` and is seen within one slice.
            while not stop:
                wait = due - time.monotonic()
                if wait <= 0:
                    break
                time.sleep(min(wait, STOP_SLICE))
            if stop:
                break
            payload = bytes(data)
            publishers[topic].publish(payload)
            if live is not None:
                live[topic](payload)
            published += 1
        if stop or not loop:
            break
    return published


def replay(
    plan: ReplayPlan,
    *,
    rate: float = 1.0,
    loop: bool = False,
    wait_subscribers: int = 0,
    wait_timeout: float = 30.0,
    wait_settle: float = 0.0,
    stop: list[int] | None = None,
    log: Callable[[str], object] = print,
    live: Mapping[str, Callable[[bytes], object]] | None = None,
) -> int:
    """Publish a plan; returns the exit status (module docstring of
    :mod:`tirebench_bringup.replay`).  ``live``: output topic → a function that gets each
    message too (:meth:`tirebench_bringup.live_server.LiveTopic.offer`)."""
    stop = stop if stop is not None else []
    if stop:  # a signal while rclpy started
        return 128 + int(stop[0])
    node = Node("replay", namespace="/tirebench", enable_rosout=False)
    try:
        publishers = {
            topic: node.create_publisher(message_class(type_name), topic, qos_profile(profiles))
            for topic, (type_name, profiles) in plan.topics.items()
        }
        if wait_subscribers > 0:
            status = _wait_for_subscribers(
                publishers, plan, wait_subscribers, wait_timeout, stop, log
            )
            if status is not None:
                return status
            # The subscribers' readers may not have matched these writers yet (DDS discovery is
            # per participant; a VOLATILE sample reaching a reader before that is lost).
            settled = time.monotonic() + wait_settle
            while not stop and time.monotonic() < settled:
                time.sleep(min(STOP_SLICE, max(0.0, settled - time.monotonic())))
            if stop:
                return 128 + int(stop[0])
        started = time.monotonic()
        published = _publish(plan, publishers, rate, loop, stop, live)
        deadline = time.monotonic() + ACK_TIMEOUT
        for publisher in publishers.values():
            while (
                not stop
                and time.monotonic() < deadline
                and not publisher.wait_for_all_acked(Duration(seconds=STOP_SLICE))
            ):
                pass
        log(
            f"tirebench replay: published {published} messages in {time.monotonic() - started:.3f} "
            "s" + (f" (stopped by {signal.Signals(stop[0]).name})" if stop else "")
        )
        return 128 + int(stop[0]) if stop else 0
    finally:
        node.destroy_node()
