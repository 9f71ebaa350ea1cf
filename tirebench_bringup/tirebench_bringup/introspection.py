"""``tirebench graph``: look at a running graph without the ros2 CLI.

    tirebench graph nodes                 nodes of the graph
    tirebench graph topics [-v]           topics with types (-v: endpoints and QoS)
    tirebench graph echo TOPIC [-n N]     print messages of a tirebench/std topic
    tirebench graph rate TOPIC [-w S]     message rate of a topic over a window

Like ``ros2 node list``, ``ros2 topic list -v``, ``ros2 topic echo`` and
``ros2 topic hz``, on the same graph API (rclpy), for machines where only the
PyPI ROS is installed.  It joins the graph of the current ROS_DOMAIN_ID
(``source tools/env.sh`` first, or set ROS_DOMAIN_ID to a launch's).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Protocol

from rclpy.topic_endpoint_info import TopicEndpointInfo

from tirebench_bag.message_definitions import message_class
from tirebench_bringup.graph import GraphObserver
from tirebench_bringup.ros_environment import check_loopback_only
from tirebench_node.topics import BENCH_QOS


class RosMessage(Protocol):
    """A rosidl-generated message (its class carries no types): its fields by name."""

    def get_fields_and_field_types(self) -> dict[str, str]: ...


def installed_message_class(type_name: str) -> type[RosMessage]:
    """The Python class of a topic's type, or exit naming the type that is not installed."""
    try:
        return message_class(type_name)
    except (ValueError, ImportError, AttributeError) as error:
        raise SystemExit(f"cannot load message type {type_name!r}: {error}") from error


def message_as_yaml(message: RosMessage, indent: str = "") -> str:
    """Render a message like ``ros2 topic echo`` does (field: value lines)."""
    lines = []
    for field in message.get_fields_and_field_types():
        value = getattr(message, field)
        if hasattr(value, "get_fields_and_field_types"):
            lines.append(f"{indent}{field}:")
            lines.append(message_as_yaml(value, indent + "  "))
        else:
            if hasattr(value, "tolist"):
                value = value.tolist()
            lines.append(
                f"{indent}{field}: {value!r}"
                if isinstance(value, str)
                else f"{indent}{field}: {value}"
            )
    return "\n".join(lines)


def _qos_text(info: TopicEndpointInfo) -> str:
    """Reliability and durability (what DDS discovery tells; the history kind is not sent)."""
    qos = info.qos_profile
    parts = [qos.reliability.name.lower(), qos.durability.name.lower()]
    if qos.history.name not in ("UNKNOWN", "SYSTEM_DEFAULT"):
        parts.append(qos.history.name.lower())
    return ", ".join(parts)


def _resolve_topic_type(observer: GraphObserver, topic: str, wait: float) -> str:
    if not observer.wait_for(lambda: topic in observer.topic_types(), wait):
        raise SystemExit(
            f"topic {topic} is not in the graph (ROS_DOMAIN_ID="
            f"{os.environ.get('ROS_DOMAIN_ID')}); known: "
            f"{', '.join(sorted(observer.topic_types())) or 'none'}"
        )
    return observer.topic_types()[topic][0]


def settle(
    observer: GraphObserver, longest: float, quiet: float = 1.0, shortest: float = 2.5
) -> None:
    """Spin until discovery has had time to find the graph and it stopped changing.

    Without the ros2 daemon every query starts from nothing: this process must
    discover each other participant itself, and some answer later than others
    (measured on a loaded 2-core machine: more than a second after the first
    ones), so a fixed minimum comes before the "no change for ``quiet`` s" rule.
    """
    started = time.monotonic()
    snapshot, unchanged_since = None, time.monotonic()
    while time.monotonic() - started < longest:
        observer.spin(0.1)
        now = time.monotonic()
        current = (tuple(observer.node_names()), tuple(sorted(observer.topic_types())))
        if current != snapshot:
            snapshot, unchanged_since = current, now
        elif now - started >= shortest and snapshot[0] and now - unchanged_since >= quiet:
            return


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tirebench graph", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("nodes", help="list nodes")
    topics = sub.add_parser("topics", help="list topics and types")
    topics.add_argument(
        "-v", "--verbose", action="store_true", help="publishers and subscribers with their QoS"
    )
    echo = sub.add_parser("echo", help="print messages of a topic")
    echo.add_argument("topic")
    echo.add_argument("-n", "--count", type=int, default=1, help="messages to print (default 1)")
    echo.add_argument("--timeout", type=float, default=10.0)
    rate = sub.add_parser("rate", help="measure the message rate of a topic")
    rate.add_argument("topic")
    rate.add_argument("-w", "--window", type=float, default=2.0, help="seconds to measure")
    parser.add_argument(
        "--discovery-wait",
        type=float,
        default=10.0,
        help="at most this many seconds to let discovery settle (default 10)",
    )
    return parser


def list_topics(observer: GraphObserver, verbose: bool) -> int:
    for topic, types in sorted(observer.topic_types().items()):
        print(f"{topic} [{', '.join(types)}]")
        if verbose:
            for kind, infos in (
                ("publisher", observer.publishers(topic)),
                ("subscriber", observer.subscribers(topic)),
            ):
                for info in infos:
                    node = info.node_namespace.rstrip("/") + "/" + info.node_name
                    print(f"    {kind}: {node} ({_qos_text(info)})")
    return 0


def echo(observer: GraphObserver, topic: str, count: int, timeout: float) -> int:
    type_name = _resolve_topic_type(observer, topic, timeout)
    messages = observer.collect(
        topic, installed_message_class(type_name), count, timeout=timeout, qos=BENCH_QOS
    )
    for message in messages:
        print(message_as_yaml(message))
        print("---")
    if len(messages) < count:
        print(f"only {len(messages)} of {count} messages within {timeout} s", file=sys.stderr)
        return 1
    return 0


def rate(observer: GraphObserver, topic: str, window: float) -> int:
    type_name = _resolve_topic_type(observer, topic, 10.0)
    arrivals: list[float] = []
    subscription = observer.node.create_subscription(
        installed_message_class(type_name),
        topic,
        lambda _msg: arrivals.append(time.monotonic()),
        BENCH_QOS,
        raw=True,
    )
    observer.spin(window)
    observer.node.destroy_subscription(subscription)
    if len(arrivals) < 2:
        print(f"{topic}: {len(arrivals)} messages in {window} s")
        return 1
    span = arrivals[-1] - arrivals[0]
    print(
        f"{topic}: {(len(arrivals) - 1) / span:.1f} msg/s "
        f"({len(arrivals)} messages over {span:.3f} s)"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    check_loopback_only(os.environ)
    with GraphObserver("tirebench_graph_cli") as observer:
        settle(observer, args.discovery_wait)
        if args.command == "nodes":
            for name in observer.node_names():
                print(name)
        elif args.command == "topics":
            return list_topics(observer, args.verbose)
        elif args.command == "echo":
            return echo(observer, args.topic, args.count, args.timeout)
        elif args.command == "rate":
            return rate(observer, args.topic, args.window)
    return 0


if __name__ == "__main__":
    sys.exit(main())
