"""``tirebench replay --live``: what is replayed, served to Foxglove too.

Through the live view's WebSocket server (:mod:`tirebench_bringup.live_server`),
with the bag's own ``ros2msg`` schemas and the recorded CDR bytes.  Imported only
for a replay with ``--live``: the Foxglove SDK is loaded for nothing else.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from tirebench_bag import RawBag, full_definition_text
from tirebench_bringup.live_options import check_rate, parse_address
from tirebench_bringup.live_server import LiveServer, LiveTopic
from tirebench_bringup.replay_plan import ReplayPlan

VIEWER_POLL = 0.05  # [s] between looks for a viewer (and at the stop list)


def live_topics(
    live: LiveServer, bag: RawBag, plan: ReplayPlan, remap: dict[str, str]
) -> dict[str, LiveTopic]:
    """Advertise every planned topic on a :class:`~tirebench_bringup.live_server.LiveServer`, with
    the bag's schema text (a synthesised /clock: the installed definition)."""
    source = {remap.get(name, name): name for name in bag.channels}
    served = {}
    for topic, (type_name, _) in plan.topics.items():
        channel = bag.channels.get(source.get(topic, topic))
        definition = channel.schema_text if channel is not None else full_definition_text(type_name)
        served[topic] = live.add_topic(topic, type_name, definition)
    return served


class LiveReplay:
    """A live view server with every topic of a replay plan advertised.

    Raises:
        LiveViewError: a bad address or rate, or the address cannot be bound.
    """

    def __init__(
        self, address: str, rate: float, bag: RawBag, plan: ReplayPlan, remap: dict[str, str]
    ) -> None:
        host, port = parse_address(address)
        self.server = LiveServer(host, port, rate=check_rate(rate))
        self.topics = live_topics(self.server, bag, plan, remap)

    def offers(self) -> dict[str, Callable[[bytes], object]]:
        """Output topic → the function that hands one message to the viewers."""
        return {topic: live.offer for topic, live in self.topics.items()}

    @property
    def url(self) -> str:
        return self.server.url

    def wait_for_viewer(self, seconds: float, stop: list[int]) -> None:
        """Until a viewer subscribed, ``seconds`` passed or a signal came."""
        deadline = time.monotonic() + max(seconds, 0.0)
        while self.server.viewers() == 0 and time.monotonic() < deadline and not stop:
            time.sleep(VIEWER_POLL)

    def close(self) -> None:
        """Print what was served and stop the server."""
        print(f"tirebench replay: live view {self.server.summary()}", flush=True)
        self.server.stop()
