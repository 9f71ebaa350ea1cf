"""``tirebench replay BAG``: republish a recorded bag.

Two clocks to pace by:

``--clock log`` (default)
    Messages go out in receive order, spaced as they were received
    (``log_time``), sped up or slowed down by ``--rate``.
``--clock sim``
    Messages go out in the order of their own stamps (``publish_time``: the
    bench time of the tirebench messages, the ``/clock`` time of Clock
    messages), paced by that simulated time at ``--rate``; the bag's
    ``/clock`` goes out with them, so nodes with ``use_sim_time`` follow the
    recorded bench time.  A bag without ``/clock`` gets one synthesised from
    the stamps (``--no-clock`` to leave it out).  Topics whose stamps are not
    bench time (``/diagnostics`` is stamped with the wall clock) are placed by
    their receive time: each goes out with the bench-time message received
    closest to it (``--foreign-stamps drop`` leaves them out, with a note).

The bytes published are the recorded CDR bytes, unchanged.  Each topic is
published with the QoS its recorded publishers offered (reliability and
durability; KEEP_ALL history unless they recorded KEEP_LAST), so a
recorded ``PlantState`` stream reaches a controller node exactly as the plant
sent it — e.g. to drive a different controller with a recorded plant
(``--topics /tirebench/plant_state /tirebench/reference``).  ``--remap
FROM:=TO`` renames topics; ``--wait-subscribers N`` holds the first message
until every publisher but ``/clock``'s has N subscribers (nothing is lost to
discovery);
``--loop`` repeats until interrupted.

A bag cut short is replayed with a warning; a damaged bag (a chunk failing
its CRC) is refused unless ``--skip-damaged`` (then its intact chunks go out,
with a warning).  SIGINT and SIGTERM stop a replay within a fraction of a
second in every state (waiting for subscribers, between messages, however
far apart): no sleep is longer than 50 ms.

``--live [HOST:]PORT`` also serves what is replayed to Foxglove through the live
view's WebSocket server (:mod:`tirebench_bringup.live_server`), with the bag's
own ``ros2msg`` schemas and CDR bytes; ``--live-rate HZ`` decimates it,
``--live-wait S`` waits up to S seconds for a viewer before the first message.

Node name ``/tirebench/replay``.  Exit status: 0 done; 1 the bag cannot be
read; 2 bad arguments or a bad bag (damaged, files of several runs); 3
subscribers never came; 130 / 143 stopped by SIGINT / SIGTERM.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tirebench_bag.errors import BagError
from tirebench_bag.loader import RawBag, RawMessage, read_raw
from tirebench_bag.message_definitions import message_class, normalize_type_name
from tirebench_bag.qos import QosProfileRecord, parse_qos_profiles

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile

CLOCK_TOPIC = "/clock"
STOP_SLICE = 0.05  # [s] longest sleep between looks at the stop flag
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"


@dataclass
class ReplayPlan:
    """What to publish, in order, and when (seconds after the start, before the rate)."""

    topics: dict[str, tuple[str, list[QosProfileRecord]]]  # output topic -> (type, offered QoS)
    messages: list[tuple[float, str, bytes | memoryview]]  # (offset [s], output topic, data)
    clock_topic: str | None = None  # the output name of /clock, if it is published
    notes: list[str] = field(default_factory=list)  # what the plan changed (foreign stamps, ...)

    @property
    def duration(self) -> float:
        """Seconds from the first message to the last, before the rate."""
        return self.messages[-1][0] if self.messages else 0.0


def _clock_bytes(nanoseconds: int) -> bytes:
    """A serialized rosgraph_msgs/Clock (CDR little endian) for ``nanoseconds``."""
    sec, nanosec = divmod(nanoseconds, 1_000_000_000)
    return (
        b"\x00\x01\x00\x00" + sec.to_bytes(4, "little", signed=True) + nanosec.to_bytes(4, "little")
    )


def bench_time_topics(bag: RawBag, topics: set[str]) -> tuple[set[str], set[str]]:
    """(topics stamped in bench time, topics that are not) among ``topics``.

    The bench timeline is ``/clock``'s stamps (else the stamps of the topic with the most messages);
    a topic whose stamps mostly fall outside it (by more than a second) is stamped by another clock.
    """
    import numpy as np

    stamps: dict[str, list[int]] = {}
    for message in bag.messages:
        if message.topic in topics or message.topic == CLOCK_TOPIC:
            stamps.setdefault(message.topic, []).append(message.publish_time)
    if not stamps:
        return set(topics), set()
    base = CLOCK_TOPIC if CLOCK_TOPIC in stamps else max(stamps, key=lambda t: len(stamps[t]))
    low, high = min(stamps[base]) - 1_000_000_000, max(stamps[base]) + 1_000_000_000
    foreign = set()
    for topic in topics:
        values = np.asarray(stamps.get(topic, []), dtype=np.int64)
        if values.size and np.mean((values < low) | (values > high)) > 0.5:
            foreign.add(topic)
    return set(topics) - foreign, foreign


def plan_replay(
    bag: RawBag,
    *,
    clock: str = "log",
    topics: list[str] | None = None,
    remap: dict[str, str] | None = None,
    synthesize_clock: bool = True,
    foreign_stamps: str = "log",
) -> ReplayPlan:
    """Order and time the bag's messages for :func:`replay` (see module docstring).

    ``foreign_stamps`` (``--clock sim``): ``log`` places messages stamped by another clock by their
    receive time, ``drop`` leaves them out; either way the plan's notes say so.

    Raises:
        BagError: an unknown topic is asked for, or a bad clock mode.
    """
    import numpy as np

    if clock not in ("log", "sim"):
        raise BagError(f"clock must be 'log' or 'sim', got {clock!r}")
    if foreign_stamps not in ("log", "drop"):
        raise BagError(f"foreign_stamps must be 'log' or 'drop', got {foreign_stamps!r}")
    remap = remap or {}
    available = set(bag.channels)
    wanted = set(topics) if topics else set(available)
    missing = sorted(wanted - available)
    if missing:
        raise BagError(
            f"bag {bag.directory} has no topic {', '.join(missing)} (it has: "
            f"{', '.join(sorted(available))})"
        )
    if clock == "sim" and synthesize_clock and CLOCK_TOPIC in available:
        wanted.add(CLOCK_TOPIC)  # the bag's own /clock goes out with the messages
    selected = [m for m in bag.messages if m.topic in wanted]
    plan_topics = {
        remap.get(t, t): (
            normalize_type_name(bag.channels[t].schema_name),
            parse_qos_profiles(bag.channels[t].metadata.get("offered_qos_profiles")),
        )
        for t in wanted
        if t in bag.channels
    }
    if clock == "log":
        start = selected[0].log_time if selected else 0
        timed: list[tuple[float, str, bytes | memoryview]] = [
            ((m.log_time - start) * 1e-9, remap.get(m.topic, m.topic), m.data) for m in selected
        ]
        return ReplayPlan(
            plan_topics,
            timed,
            remap.get(CLOCK_TOPIC, CLOCK_TOPIC) if CLOCK_TOPIC in wanted else None,
        )
    _, foreign = bench_time_topics(bag, wanted)
    notes: list[str] = []
    stamps: dict[
        int, int
    ] = {}  # id(message) -> the bench time it goes out at, for foreign-stamped ones
    ordered = sorted(
        selected, key=lambda m: m.publish_time
    )  # stable: equal stamps keep receive order
    if foreign:
        bench = [m for m in selected if m.topic not in foreign]
        others = [m for m in selected if m.topic in foreign]
        if foreign_stamps == "drop" or not bench:
            notes.append(
                f"{', '.join(sorted(foreign))}: stamped by another clock than the bench's (e.g. "
                "wall "
                f"time); {len(others)} messages left out of the --clock sim replay"
            )
            ordered = sorted(bench, key=lambda m: m.publish_time)
            for topic in foreign:
                plan_topics.pop(remap.get(topic, topic), None)
        else:
            # Each goes out with the bench-time message received closest before it.
            log_times = np.asarray([m.log_time for m in bench], dtype=np.int64)
            order = np.argsort(log_times, kind="stable")
            position = (
                np.searchsorted(log_times[order], [m.log_time for m in others], side="right") - 1
            )
            anchor = [bench[order[max(p, 0)]].publish_time for p in position.tolist()]
            notes.append(
                f"{', '.join(sorted(foreign))}: stamped by another clock than the bench's (e.g. "
                "wall "
                f"time); its {len(others)} messages are placed by their receive time"
            )
            keyed = [(m.publish_time, 0, m) for m in bench] + [
                (a, 1, m) for a, m in zip(anchor, others, strict=True)
            ]
            keyed.sort(key=lambda item: (item[0], item[1]))
            ordered = [m for *_, m in keyed]
            stamps = {id(m): a for a, kind, m in keyed if kind == 1}

    def stamp_of(message: RawMessage) -> int:
        return stamps.get(id(message), message.publish_time)

    messages: list[tuple[float, str, bytes | memoryview]] = []
    start = stamp_of(ordered[0]) if ordered else 0
    make_clock = synthesize_clock and CLOCK_TOPIC not in bag.channels
    if make_clock:
        plan_topics[remap.get(CLOCK_TOPIC, CLOCK_TOPIC)] = (CLOCK_TYPE, [])
    last_stamp = None
    for message in ordered:
        stamp = stamp_of(message)
        offset = (stamp - start) * 1e-9
        if make_clock and stamp != last_stamp:
            messages.append((offset, remap.get(CLOCK_TOPIC, CLOCK_TOPIC), _clock_bytes(stamp)))
            last_stamp = stamp
        messages.append((offset, remap.get(message.topic, message.topic), message.data))
    has_clock = make_clock or CLOCK_TOPIC in wanted
    return ReplayPlan(
        plan_topics, messages, remap.get(CLOCK_TOPIC, CLOCK_TOPIC) if has_clock else None, notes
    )


def _qos(profiles: list[QosProfileRecord]) -> QoSProfile:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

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


def live_topics(live: Any, bag: RawBag, plan: ReplayPlan, remap: dict[str, str]) -> dict[str, Any]:
    """Advertise every planned topic on a :class:`~tirebench_bringup.live_server.LiveServer`, with
    the bag's schema text (a synthesised /clock: the installed definition)."""
    from tirebench_bag.message_definitions import full_definition_text

    source = {remap.get(name, name): name for name in bag.channels}
    served = {}
    for topic, (type_name, _) in plan.topics.items():
        channel = bag.channels.get(source.get(topic, topic))
        definition = channel.schema_text if channel is not None else full_definition_text(type_name)
        served[topic] = live.add_topic(topic, type_name, definition)
    return served


def replay(
    plan: ReplayPlan,
    *,
    rate: float = 1.0,
    loop: bool = False,
    wait_subscribers: int = 0,
    wait_timeout: float = 30.0,
    stop: list[int] | None = None,
    log: Callable[[str], object] = print,
    live: dict[str, Any] | None = None,
) -> int:
    """Publish a plan; returns the exit status (module docstring).  ``live``: output topic →
    :class:`~tirebench_bringup.live_server.LiveTopic` that gets each message too."""
    from rclpy.duration import Duration
    from rclpy.node import Node

    stop = stop if stop is not None else []
    if stop:  # a signal while rclpy started
        return 128 + int(stop[0])
    node = Node("replay", namespace="/tirebench", enable_rosout=False)
    try:
        publishers = {
            topic: node.create_publisher(message_class(type_name), topic, _qos(profiles))
            for topic, (type_name, profiles) in plan.topics.items()
        }
        if wait_subscribers > 0:
            # /clock is left out: many nodes never subscribe to it.
            awaited = {t: p for t, p in publishers.items() if t != plan.clock_topic} or publishers
            deadline = time.monotonic() + wait_timeout
            while any(p.get_subscription_count() < wait_subscribers for p in awaited.values()):
                if stop:
                    return 128 + int(stop[0])
                if time.monotonic() > deadline:
                    lacking = [
                        t
                        for t, p in awaited.items()
                        if p.get_subscription_count() < wait_subscribers
                    ]
                    log(
                        f"tirebench replay: no {wait_subscribers} subscriber(s) on "
                        f"{', '.join(lacking)} "
                        f"after {wait_timeout:g} s"
                    )
                    return 3
                time.sleep(0.02)
        published = 0
        started = time.monotonic()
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
                    live[topic].offer(payload)
                published += 1
            if stop or not loop:
                break
        deadline = time.monotonic() + 5.0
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


def _remaps(items: list[str]) -> dict[str, str]:
    out = {}
    for item in items:
        source, sep, target = item.partition(":=")
        if not sep or not source or not target:
            raise ValueError(
                f"remap {item!r} must be FROM:=TO (e.g. /tirebench/plant_state:=/other/plant_state)"
            )
        out[source] = target
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tirebench replay", description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="bag directory (or .mcap file)")
    parser.add_argument("--rate", type=float, default=1.0, help="speed factor (2 = twice as fast)")
    parser.add_argument(
        "--clock",
        choices=("log", "sim"),
        default="log",
        help="pace by receive time (log) or by the messages' bench time with /clock (sim)",
    )
    parser.add_argument("--topics", nargs="+", help="topics to replay (default: all)")
    parser.add_argument("--remap", action="append", default=[], metavar="FROM:=TO")
    parser.add_argument("--loop", action="store_true", help="repeat until interrupted")
    parser.add_argument(
        "--no-clock", action="store_true", help="with --clock sim: publish no /clock"
    )
    parser.add_argument(
        "--wait-subscribers",
        type=int,
        default=0,
        metavar="N",
        help="start once every topic has N subscribers",
    )
    parser.add_argument("--wait-timeout", type=float, default=30.0)
    parser.add_argument(
        "--live",
        metavar="[HOST:]PORT",
        help="also serve the replay to Foxglove (WebSocket) on PORT, bound to HOST "
        "(default 127.0.0.1); PORT 0 = any free port",
    )
    parser.add_argument(
        "--live-rate",
        type=float,
        default=0.0,
        metavar="HZ",
        help="with --live: at most HZ messages per topic per second of bench time (0 = all)",
    )
    parser.add_argument(
        "--live-wait",
        type=float,
        default=0.0,
        metavar="S",
        help="with --live: wait up to S seconds for a viewer before the first message",
    )
    parser.add_argument(
        "--skip-damaged",
        action="store_true",
        help="replay a damaged bag's intact chunks (default: refuse a damaged bag)",
    )
    parser.add_argument(
        "--foreign-stamps",
        choices=("log", "drop"),
        default="log",
        help="--clock sim: topics not stamped in bench time (/diagnostics) are placed by receive "
        "time (log) or left out (drop)",
    )
    args = parser.parse_args(argv)
    if not args.rate > 0 or args.rate != args.rate or args.rate == float("inf"):
        parser.error(f"--rate must be a finite number > 0, got {args.rate}")
    if args.live is None and (args.live_rate or args.live_wait):
        parser.error("--live-rate and --live-wait need --live [HOST:]PORT")
    stop: list[int] = []
    previous = {
        s: signal.signal(s, lambda signum, _f: stop.append(signum))
        for s in (signal.SIGINT, signal.SIGTERM)
    }
    try:
        return _run(args, stop)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _run(args: argparse.Namespace, stop: list[int]) -> int:
    from tirebench_bag.errors import DamagedBagError, MixedRunsError

    try:
        remap = _remaps(args.remap)
        wanted = (
            None
            if not args.topics
            else list(args.topics)
            + ([CLOCK_TOPIC] if args.clock == "sim" and not args.no_clock else [])
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # printed below, one line each
            bag = read_raw(args.bag, wanted, damaged="skip" if args.skip_damaged else "refuse")
        plan = plan_replay(
            bag,
            clock=args.clock,
            topics=args.topics,
            remap=remap,
            synthesize_clock=not args.no_clock,
            foreign_stamps=args.foreign_stamps,
        )
    except (ValueError, DamagedBagError, MixedRunsError) as error:
        print(f"tirebench replay: {' '.join(str(error).split())}", file=sys.stderr)
        return 2
    except (BagError, OSError) as error:
        print(f"tirebench replay: {' '.join(str(error).split())}", file=sys.stderr)
        return 1
    for note in [*bag.warnings, *plan.notes]:
        print(f"tirebench replay: warning: {' '.join(note.split())}", file=sys.stderr, flush=True)
    if stop:
        return 128 + int(stop[0])

    live = None
    if args.live is not None:
        from tirebench_bringup.live_server import (
            LiveServer,
            LiveViewError,
            check_rate,
            parse_address,
        )

        try:
            host, port = parse_address(args.live)
            live = LiveServer(host, port, rate=check_rate(args.live_rate))
            served = live_topics(live, bag, plan, remap)
        except LiveViewError as error:
            print(f"tirebench replay: {error}", file=sys.stderr)
            return 2
        print(
            f"tirebench replay: live view on {live.url} (Foxglove: Open connection -> "
            f"Foxglove WebSocket -> {live.url})",
            flush=True,
        )
        deadline = time.monotonic() + max(args.live_wait, 0.0)
        while live.viewers() == 0 and time.monotonic() < deadline and not stop:
            time.sleep(0.05)

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    # Explicit arguments: this command's own options (--remap A:=B) are not ROS arguments.
    rclpy.init(args=["tirebench_replay"], signal_handler_options=SignalHandlerOptions.NO)
    try:
        return replay(
            plan,
            rate=args.rate,
            loop=args.loop,
            wait_subscribers=args.wait_subscribers,
            wait_timeout=args.wait_timeout,
            stop=stop,
            log=lambda text: print(text, flush=True),
            live=served if live is not None else None,
        )
    finally:
        if live is not None:
            print(f"tirebench replay: live view {live.summary()}", flush=True)
            live.stop()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
