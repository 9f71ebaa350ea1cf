"""What ``tirebench replay`` publishes, in which order and when: the plan of a replay.

:func:`plan_replay` orders and times a bag's messages (read undecoded,
:func:`tirebench_bag.read_raw`) by one of two clocks — receive time (``log``) or
the messages' own stamps (``sim``: bench time, with a ``/clock`` synthesised
when the bag has none) — and names each topic's type and the QoS its recorded
publishers offered.  Nothing here touches ROS; :mod:`tirebench_bringup.replay`
publishes the plan.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from tirebench_bag import BagError, RawBag, RawMessage, normalize_type_name, parse_qos_profiles
from tirebench_bag.qos import QosProfileRecord

CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
CLOCKS = ("log", "sim")
FOREIGN_STAMPS = ("log", "drop")

#: One planned message: (offset [s] after the start, before the rate; output topic; CDR bytes).
PlannedMessage = tuple[float, str, bytes | memoryview]


@dataclass
class ReplayPlan:
    """What to publish, in order, and when (seconds after the start, before the rate)."""

    topics: dict[str, tuple[str, list[QosProfileRecord]]]  # output topic -> (type, offered QoS)
    messages: list[PlannedMessage]  # (offset [s], output topic, data)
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


def _wanted_topics(
    bag: RawBag, clock: str, topics: list[str] | None, synthesize_clock: bool
) -> set[str]:
    """The bag's topics to replay (all when ``topics`` is empty); ``--clock sim`` adds the bag's
    own /clock.

    Raises:
        BagError: a topic the bag does not have.
    """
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
    return wanted


def plan_replay(
    bag: RawBag,
    *,
    clock: str = "log",
    topics: list[str] | None = None,
    remap: dict[str, str] | None = None,
    synthesize_clock: bool = True,
    foreign_stamps: str = "log",
) -> ReplayPlan:
    """Order and time the bag's messages for :func:`tirebench_bringup.replay.replay` (see the
    module docstring of :mod:`tirebench_bringup.replay`).

    ``foreign_stamps`` (``--clock sim``): ``log`` places messages stamped by another clock by their
    receive time, ``drop`` leaves them out; either way the plan's notes say so.

    Raises:
        BagError: an unknown topic is asked for, or a bad clock mode.
    """
    if clock not in CLOCKS:
        raise BagError(f"clock must be 'log' or 'sim', got {clock!r}")
    if foreign_stamps not in FOREIGN_STAMPS:
        raise BagError(f"foreign_stamps must be 'log' or 'drop', got {foreign_stamps!r}")
    remap = remap or {}
    wanted = _wanted_topics(bag, clock, topics, synthesize_clock)
    selected = [m for m in bag.messages if m.topic in wanted]
    plan_topics = {
        remap.get(t, t): (
            normalize_type_name(bag.channels[t].schema_name),
            parse_qos_profiles(bag.channels[t].metadata.get("offered_qos_profiles")),
        )
        for t in wanted
        if t in bag.channels
    }
    clock_out = remap.get(CLOCK_TOPIC, CLOCK_TOPIC)
    if clock == "log":
        start = selected[0].log_time if selected else 0
        timed: list[PlannedMessage] = [
            ((m.log_time - start) * 1e-9, remap.get(m.topic, m.topic), m.data) for m in selected
        ]
        return ReplayPlan(plan_topics, timed, clock_out if CLOCK_TOPIC in wanted else None)
    _, foreign = bench_time_topics(bag, wanted)
    notes: list[str] = []
    ordered, stamp_of, dropped = _bench_time_order(selected, foreign, foreign_stamps, notes)
    if dropped:
        for topic in foreign:
            plan_topics.pop(remap.get(topic, topic), None)
    make_clock = synthesize_clock and CLOCK_TOPIC not in bag.channels
    if make_clock:
        plan_topics[clock_out] = (CLOCK_TYPE, [])
    messages = _timed_by_stamp(ordered, stamp_of, remap, clock_out if make_clock else None)
    has_clock = make_clock or CLOCK_TOPIC in wanted
    return ReplayPlan(plan_topics, messages, clock_out if has_clock else None, notes)


def _bench_time_order(
    selected: list[RawMessage], foreign: set[str], foreign_stamps: str, notes: list[str]
) -> tuple[list[RawMessage], Callable[[RawMessage], int], bool]:
    """The messages in the order of their bench time, each one's bench time, and whether the
    ``foreign`` topics were left out.

    A topic stamped by another clock (``foreign``) is left out (``drop``, or when nothing is in
    bench time) or each of its messages goes out with the bench-time message received closest
    before it; a note says which.
    """
    dropped = False
    stamps: dict[int, int] = {}  # id(message) -> the bench time it goes out at, foreign ones
    # sorted() is stable: equal stamps keep receive order
    ordered = sorted(selected, key=lambda m: m.publish_time)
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
            dropped = True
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

    return ordered, stamp_of, dropped


def _timed_by_stamp(
    ordered: list[RawMessage],
    stamp_of: Callable[[RawMessage], int],
    remap: dict[str, str],
    clock_out: str | None,
) -> list[PlannedMessage]:
    """Each message at its bench time after the first; with ``clock_out``, a synthesised Clock
    before the first message of every new stamp."""
    messages: list[PlannedMessage] = []
    start = stamp_of(ordered[0]) if ordered else 0
    last_stamp = None
    for message in ordered:
        stamp = stamp_of(message)
        offset = (stamp - start) * 1e-9
        if clock_out is not None and stamp != last_stamp:
            messages.append((offset, clock_out, _clock_bytes(stamp)))
            last_stamp = stamp
        messages.append((offset, remap.get(message.topic, message.topic), message.data))
    return messages
