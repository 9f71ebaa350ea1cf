"""The trajectory node over DDS: library values, lookahead, done flag, refusal of infeasible
maneuvers."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rosgraph_msgs.msg import Clock

from tirebench_model.parameters import load_parameter_set
from tirebench_msgs.msg import Reference
from tirebench_msgs.srv import StartManeuver
from tirebench_node import topics
from tirebench_trajectory.maneuver_presets import load_maneuver

pytestmark = pytest.mark.ros

NS = "/tirebench/"
PERIOD = 1e-3


def call_start(graph, first_step: int, maneuver: str = ""):
    client = graph.node.create_client(StartManeuver, NS + "start")
    assert graph.wait_for(client.service_is_ready, 30)
    future = client.call_async(StartManeuver.Request(maneuver=maneuver, first_step=first_step))
    assert graph.wait_for(future.done, 60)
    graph.node.destroy_client(client)
    return future.result()


def publish_clock(graph, step: int):
    publisher = getattr(graph, "_test_clock", None) or graph.node.create_publisher(
        Clock, topics.CLOCK, topics.CLOCK_QOS
    )
    graph._test_clock = publisher
    ns = round(step * PERIOD * 1e9)
    publisher.publish(Clock(clock=Time(sec=ns // 10**9, nanosec=ns % 10**9)))


def test_references_follow_the_clock_and_equal_the_library(node_launcher, graph):
    node_launcher.run_node(
        "tirebench_trajectory",
        "trajectory_node",
        "-p",
        "maneuver:=ramp",
        "-p",
        "lookahead_steps:=5",
    )
    received: dict[int, Reference] = {}
    graph.node.create_subscription(
        Reference,
        NS + topics.REFERENCE,
        lambda m: received.__setitem__(m.step, m),
        topics.BENCH_QOS,
    )
    assert graph.wait_for_endpoints(NS + topics.REFERENCE, publishers=1, timeout=30)
    graph.spin(0.5)
    first = 1000  # the maneuver's t = 0 is plant step 1000
    response = call_start(graph, first)
    assert response.success, response.message
    assert response.last_step == first + 10_000 and response.duration == 10.0
    assert graph.wait_for(lambda: len(received) == 6, 10)
    graph.spin(0.3)
    assert sorted(received) == list(range(first, first + 6))  # lookahead only, no clock yet
    publish_clock(graph, first - 500)  # the bench from before the maneuver: not followed
    graph.spin(0.3)
    assert max(received) == first + 5
    publish_clock(graph, first)  # the bench reset to the maneuver's first step
    publish_clock(graph, first + 100)
    assert graph.wait_for(lambda: first + 105 in received, 10)
    graph.spin(0.3)
    assert max(received) == first + 105

    params = load_parameter_set("bench")
    library = load_maneuver("ramp", params).trajectory(params).sample_steps(PERIOD, 0, 106)
    for j in range(106):
        message = received[first + j]
        assert message.header.stamp.sec * 10**9 + message.header.stamp.nanosec == round(
            (first + j) * PERIOD * 1e9
        )
        for name in (
            "roller_surface_speed",
            "roller_surface_snap",
            "slip_velocity",
            "slip_velocity_acceleration",
            "current",
            "current_rate",
            "voltage",
        ):
            assert getattr(message, name) == getattr(library, name)[j], (j, name)
        assert message.feasible and not message.done
    publish_clock(graph, first + 10_000)
    # The jump publishes the remaining 9 895 samples in one burst (KEEP_ALL, reliable); this
    # process takes each through the rclpy executor, which at the suite's load can take more
    # than 20 s.  The wait ends as soon as the last step is in.
    assert graph.wait_for(lambda: first + 10_000 in received, 120)
    assert received[first + 10_000].done
    assert np.all([not received[k].done for k in received if k != first + 10_000])


def test_infeasible_maneuver_is_refused_with_the_report(node_launcher, graph):
    node_launcher.run_node(
        "tirebench_trajectory",
        "trajectory_node",
        "-p",
        "parameter_set:=thesis_2008",
        "-p",
        "maneuver:=constant",
    )
    response = call_start(graph, 0)
    assert not response.success
    assert "INFEASIBLE" in response.message.upper()
    assert "2.23" in response.message  # |mu_d| ~ 2.24 against mu_s = 0.9
    assert "degenerate" in response.message
