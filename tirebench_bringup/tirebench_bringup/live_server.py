"""The live view's server: serialized ROS 2 messages to Foxglove over its WebSocket protocol.

One :class:`LiveServer` is a Foxglove SDK WebSocket server (``foxglove.start_server``)
with one channel per topic: message encoding ``cdr`` and a ``ros2msg`` schema —
the same schema text the recorder writes into a bag (``.msg`` text with its
dependencies, :func:`tirebench_bag.message_definitions.full_definition_text`)
— so Foxglove decodes a live topic exactly as it decodes that topic in a bag.  The
CDR bytes are passed through unchanged: nothing is deserialized here.

Who feeds it: the live-view node (messages taken raw from DDS) and
``tirebench replay --live`` (messages read from a bag).  Neither may be slowed by
a viewer, so :meth:`LiveTopic.offer` never blocks: the SDK queues each message for
each subscribed viewer in a bounded outbox (``backlog`` messages) and, when a
viewer does not read fast enough, drops that viewer's oldest queued message.  The
SDK does not report how many it dropped; it logs ``outbox for client … full`` (at
most once per 30 s), which :class:`LiveServer` counts as ``viewer_overflows``.

Decimation (``rate`` > 0): per topic, a message is forwarded only when its stamp
(the header stamp: bench time; else the receive time) enters a new 1/rate
interval, so a 1 kHz bench viewed at ``rate = 50`` sends every 20th step — the
same steps whatever the wall-clock timing, as lockstep runs are replayable.

Counts per topic (:class:`TopicServeCounts`): ``received`` (offered), ``served``
(handed to the server with at least one viewer subscribed), ``decimated``
(skipped by the rate), ``unwatched`` (no viewer subscribed to it then) and, from
the ``step`` numbers, ``missed`` (steps that never reached the live view: the
feeder lost them, e.g. DDS dropped them for a best-effort reader that fell
behind).

Address: ``[HOST:]PORT`` (:func:`tirebench_bringup.live_options.parse_address`); the
host defaults to 127.0.0.1 (loopback: only this machine's viewers).  Port 0 lets the
system pick one; :attr:`LiveServer.url` says which.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field

import foxglove
from foxglove import Channel, Schema
from foxglove.websocket import ChannelView, Client, ServerListener

from tirebench_bag import TopicCounts, normalize_type_name, step_reader
from tirebench_bringup.live_options import (
    DEFAULT_BACKLOG,
    DEFAULT_HOST,
    LiveViewError,
    check_rate,
    parse_address,
)
from tirebench_bringup.recording.stamps import stamp_reader

# The options' names stay importable from here, beside the server they configure.
__all__ = [
    "DEFAULT_BACKLOG",
    "DEFAULT_HOST",
    "LiveServer",
    "LiveTopic",
    "LiveViewError",
    "TopicServeCounts",
    "check_rate",
    "parse_address",
]

_SDK_LOGGER = "foxglove"
_OVERFLOW_LOGGER = "foxglove.websocket.connected_client.send_lossy"


@dataclass
class TopicServeCounts:
    """What happened to one topic's messages in the live view."""

    received: int = 0
    served: int = 0
    decimated: int = 0
    unwatched: int = 0
    steps: TopicCounts = field(default_factory=TopicCounts)

    @property
    def missed(self) -> int:
        return self.steps.missed

    def as_dict(self) -> dict[str, int]:
        return {
            "received": self.received,
            "served": self.served,
            "decimated": self.decimated,
            "unwatched": self.unwatched,
            "missed": self.missed,
        }


class LiveTopic:
    """One served topic: a Foxglove channel (cdr, ros2msg schema) and its counts."""

    def __init__(
        self, name: str, type_name: str, definition: str, channel: Channel, rate: float
    ) -> None:
        self.name = name
        self.type_name = type_name
        self.channel = channel
        self.counts = TopicServeCounts()
        # The recorder's reader of header stamps (Clock time for /clock): one rule for both.
        self._stamp = stamp_reader(type_name, definition)
        self._step = step_reader(type_name, definition)
        self._interval_ns = round(1e9 / rate) if rate > 0 else 0
        self._last_bucket: int | None = None

    def offer(self, data: bytes, received_ns: int | None = None) -> bool:
        """Hand one serialized message to the viewers; True if it was served. Never blocks."""
        counts = self.counts
        counts.received += 1
        if self._step is not None:
            counts.steps.add(self._step(data))
        now = time.time_ns() if received_ns is None else received_ns
        if self._interval_ns:
            bucket = (self._stamp(data) if self._stamp is not None else now) // self._interval_ns
            if self._last_bucket is not None and bucket == self._last_bucket:
                counts.decimated += 1
                return False
            self._last_bucket = bucket
        if not self.channel.has_sinks():
            counts.unwatched += 1
            return False
        self.channel.log(data, log_time=now)
        counts.served += 1
        return True


class _OverflowCounter(logging.Handler):
    """Counts the SDK's 'outbox for client … full' notices (its only sign of dropped messages)."""

    def __init__(self) -> None:
        super().__init__(level=logging.INFO)
        self.count = 0

    def emit(self, record: logging.LogRecord) -> None:
        if record.name == _OVERFLOW_LOGGER or "outbox" in record.getMessage():
            self.count += 1


class _ViewerListener(ServerListener):
    """The SDK's ServerListener: which viewers subscribe to what (called from the SDK's thread).

    Its other callbacks keep the Protocol's no-op defaults: the server advertises no
    capability that would call them.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.subscriptions: dict[str, set[int]] = {}
        self.events: list[str] = []

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        with self._lock:
            self.subscriptions.setdefault(channel.topic, set()).add(client.id)
            self.events.append(f"viewer {client.id} subscribed to {channel.topic}")

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        with self._lock:
            self.subscriptions.get(channel.topic, set()).discard(client.id)
            self.events.append(f"viewer {client.id} unsubscribed from {channel.topic}")

    def take_events(self) -> list[str]:
        with self._lock:
            events, self.events = self.events, []
        return events

    def viewers(self) -> int:
        with self._lock:
            return len(set().union(*self.subscriptions.values())) if self.subscriptions else 0


class LiveServer:
    """A Foxglove WebSocket server serving tirebench topics (module docstring).

    Args:
        host, port: where to listen (port 0: any free port).
        rate: decimation rate [Hz] per topic; 0 = every message.
        backlog: messages queued per viewer before its oldest is dropped.
        name: the server name viewers see.

    Raises:
        LiveViewError: a bad option, or the address cannot be bound.
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = 8765,
        rate: float = 0.0,
        backlog: int = DEFAULT_BACKLOG,
        name: str = "tirebench",
    ) -> None:
        self.rate = check_rate(rate)
        if int(backlog) < 1:
            raise LiveViewError(f"live view backlog must be >= 1 message, got {backlog}")
        self._overflows = _OverflowCounter()
        sdk_logger = logging.getLogger(_SDK_LOGGER)
        if self._overflows not in sdk_logger.handlers:
            sdk_logger.addHandler(self._overflows)
        if sdk_logger.level == logging.NOTSET or sdk_logger.level > logging.INFO:
            sdk_logger.setLevel(logging.INFO)
        foxglove.set_log_level("INFO")  # the SDK logs through Python logging from here on
        self.listener = _ViewerListener()
        # One context per server: its channels are not mixed with another server's in this process.
        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(
                name=name,
                host=host,
                port=int(port),
                server_listener=self.listener,
                message_backlog_size=int(backlog),
                context=self.context,
            )
        except (RuntimeError, OSError, ValueError) as error:
            raise LiveViewError(f"live view cannot listen on {host}:{port}: {error}") from None
        self.host = host
        self.port = self.server.port
        self.topics: dict[str, LiveTopic] = {}

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def add_topic(self, name: str, type_name: str, definition: str) -> LiveTopic:
        """Advertise ``name`` with its ros2msg schema text (from the installed .msg files or a
        bag)."""
        full_type = normalize_type_name(type_name)
        channel = Channel(
            name,
            schema=Schema(name=full_type, encoding="ros2msg", data=definition.encode()),
            message_encoding="cdr",
            context=self.context,
        )
        topic = LiveTopic(name, full_type, definition, channel, self.rate)
        self.topics[name] = topic
        return topic

    @property
    def viewer_overflows(self) -> int:
        """The SDK's 'outbox full' notices: a viewer lost messages (at most one notice per 30 s)."""
        return self._overflows.count

    def viewers(self) -> int:
        """Viewers subscribed to at least one topic now."""
        return self.listener.viewers()

    def subscribers(self, topic: str) -> int:
        return len(self.listener.subscriptions.get(topic, ()))

    def totals(self) -> dict[str, int]:
        total = {"received": 0, "served": 0, "decimated": 0, "unwatched": 0, "missed": 0}
        for topic in self.topics.values():
            for key, value in topic.counts.as_dict().items():
                total[key] += value
        total["viewer_overflows"] = self.viewer_overflows
        return total

    def summary(self) -> str:
        """One line of counts (the node logs it at exit and publishes it on /diagnostics)."""
        t = self.totals()
        return (
            f"served {t['served']} of {t['received']} messages ({t['decimated']} decimated, "
            f"{t['unwatched']} with no viewer subscribed); dropped: {t['missed']} missed before "
            "the "
            f"live view (step gaps), viewer outbox full {t['viewer_overflows']} time(s)"
        )

    def stop(self) -> None:
        self.server.stop()
        for topic in self.topics.values():
            topic.channel.close()
        logging.getLogger(_SDK_LOGGER).removeHandler(self._overflows)
