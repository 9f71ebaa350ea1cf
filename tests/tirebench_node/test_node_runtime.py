"""node_runtime.MessageWaiter: a reused wait set that can take on subscriptions made later."""

from __future__ import annotations

import time

import pytest
from std_msgs.msg import UInt64

from tirebench_node.node_runtime import ManualTakeGroup, MessageWaiter
from tirebench_node.topics import BENCH_QOS

pytestmark = pytest.mark.ros


def test_watch_makes_the_waiter_wake_for_a_subscription_made_after_it(graph):
    waiter = MessageWaiter(graph.node, [])  # as the recorder starts: nothing to wait on yet
    try:
        publisher = graph.node.create_publisher(UInt64, "/node_runtime_test/late", BENCH_QOS)
        subscription = graph.node.create_subscription(
            UInt64,
            "/node_runtime_test/late",
            lambda _m: None,
            BENCH_QOS,
            callback_group=ManualTakeGroup(),
        )
        assert graph.wait_for(lambda: publisher.get_subscription_count() == 1, timeout=10)

        publisher.publish(UInt64(data=7))
        waiter.watch([subscription])
        # Not a speed check: a wait that wakes for the message returns long before its
        # 30 s timeout, one that does not see the subscription runs the whole 30 s.
        started = time.monotonic()
        waiter.wait(30.0)
        assert time.monotonic() - started < 10.0
        assert waiter.take(subscription).data == 7
        assert waiter.take(subscription) is None

        publisher.publish(UInt64(data=8))  # the same wait set again, now watching
        started = time.monotonic()
        waiter.wait(30.0)
        assert time.monotonic() - started < 10.0
        assert waiter.take(subscription).data == 8
        graph.node.destroy_subscription(subscription)
        graph.node.destroy_publisher(publisher)
    finally:
        waiter.destroy()
