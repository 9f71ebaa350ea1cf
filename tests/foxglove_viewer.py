"""A Foxglove WebSocket viewer for the tests: what the Foxglove app does, with the `websockets`
package.

Protocol (Foxglove WebSocket protocol v1, as the pinned foxglove-sdk speaks it:
subprotocol ``foxglove.sdk.v1``): the server sends a JSON ``serverInfo`` and
``advertise`` messages (channels with topic, encoding, schemaName, schema,
schemaEncoding); the client sends ``subscribe`` with ``{id, channelId}`` pairs;
then each message arrives as a binary frame: opcode 0x01, uint32 subscription
id, uint64 log time (both little endian), the message bytes.

``read=False`` makes a viewer that subscribes and then never reads again (a
frozen Foxglove tab): a small socket receive buffer and a one-frame queue, so
the server's side fills up.
"""

from __future__ import annotations

import asyncio
import json
import socket
import struct
import threading
import time
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import urlparse

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA = 0x01


@dataclass
class Received:
    topic: str
    log_time: int
    data: bytes


@dataclass
class FoxgloveViewer:
    url: str
    topics: list[str] | None = None  # None: every advertised topic
    read: bool = True
    connect_timeout: float = 20.0
    server_info: dict[str, Any] = field(default_factory=dict)
    channels: dict[str, dict[str, Any]] = field(default_factory=dict)  # topic -> advertised channel
    messages: list[Received] = field(default_factory=list)
    subprotocol: str | None = None
    error: BaseException | None = None

    def __post_init__(self) -> None:
        self.subscribed = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> FoxgloveViewer:
        self._thread.start()
        return self

    def wait_subscribed(self, timeout: float) -> bool:
        return self.subscribed.wait(timeout)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)

    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as error:  # noqa: BLE001 (reported to the test)
            self.error = error
            self.subscribed.set()

    def _socket(self) -> socket.socket:
        address = urlparse(self.url)
        deadline = time.monotonic() + self.connect_timeout
        while True:
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            if not self.read:
                sock.setsockopt(
                    socket.SOL_SOCKET, socket.SO_RCVBUF, 4096
                )  # before connect: the window
            try:
                sock.connect((address.hostname, address.port))
                return sock
            except OSError:
                sock.close()
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)

    async def _main(self) -> None:
        import websockets

        sock = self._socket()
        async with websockets.connect(
            self.url,
            subprotocols=SUBPROTOCOLS,
            sock=sock,
            max_size=None,
            max_queue=None if self.read else 1,
            compression=None,
            close_timeout=1,
        ) as ws:
            self.subprotocol = ws.subprotocol
            wanted = None if self.topics is None else set(self.topics)
            while True:
                message = json.loads(await asyncio.wait_for(ws.recv(), self.connect_timeout))
                if message.get("op") == "serverInfo":
                    self.server_info = message
                elif message.get("op") == "advertise":
                    for channel in message["channels"]:
                        self.channels[channel["topic"]] = channel
                if self.server_info and (
                    wanted is None
                    and self.channels
                    or wanted is not None
                    and wanted <= set(self.channels)
                ):
                    break
            chosen = [self.channels[t] for t in (wanted or self.channels)]
            by_subscription = {index: channel["topic"] for index, channel in enumerate(chosen)}
            await ws.send(
                json.dumps(
                    {
                        "op": "subscribe",
                        "subscriptions": [
                            {"id": index, "channelId": channel["id"]}
                            for index, channel in enumerate(chosen)
                        ],
                    }
                )
            )
            self.subscribed.set()
            while not self._stop.is_set():
                if not self.read:
                    await asyncio.sleep(0.05)
                    continue
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.1)
                except TimeoutError:
                    continue
                if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
                    subscription, log_time = struct.unpack_from("<IQ", frame, 1)
                    self.messages.append(
                        Received(by_subscription[subscription], log_time, frame[13:])
                    )
