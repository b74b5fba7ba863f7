"""A minimal Foxglove WebSocket client (the `websockets` package), for tests and benchmarks.

It speaks what foxglove-sdk's server speaks: subprotocol `foxglove.sdk.v1`, the
server's `serverInfo` and `advertise` text messages, a `subscribe` to every advertised
channel, then binary `messageData` frames (opcode 1, uint32 subscription id, uint64
timestamp in ns, the payload). Runs its own event loop in a thread.
"""

import asyncio
import json
import struct
import threading
import time
from dataclasses import dataclass, field

import websockets

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 1


@dataclass
class Received:
    """What a client saw: the advertised channels by topic and each topic's messages."""

    channels: dict[str, dict] = field(default_factory=dict)
    # topic -> [(timestamp ns, arrival on time.monotonic, payload)]
    messages: dict[str, list[tuple[int, float, bytes]]] = field(default_factory=dict)


class FoxgloveClient:
    """Connect to `url`, subscribe to every channel, keep what arrives until `stop()`.

    `delay_s` sleeps after every message it reads: a deliberately slow viewer.
    `keep_payloads=False` keeps only the timestamps (a long benchmark run).
    """

    def __init__(self, url: str, delay_s: float = 0.0, keep_payloads: bool = True) -> None:
        self.url, self.delay_s, self.keep_payloads = url, delay_s, keep_payloads
        self.received = Received()
        self.closed_by_server = False
        self.subscribed = threading.Event()
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._main, name="foxglove client", daemon=True)

    def start(self, timeout_s: float = 10.0) -> "FoxgloveClient":
        self._thread.start()
        if not self.subscribed.wait(timeout_s):
            self.stop()
            raise TimeoutError(f"no channels advertised by {self.url} in {timeout_s} s")
        return self

    def stop(self) -> Received:
        self._stop.set()
        self._thread.join(10)
        if self._error is not None:
            raise self._error
        return self.received

    def count(self, topic: str) -> int:
        return len(self.received.messages.get(topic, ()))

    def _main(self) -> None:
        try:
            asyncio.run(self._run())
        except BaseException as e:  # handed to stop()
            self._error = e

    async def _run(self) -> None:
        async with websockets.connect(
            self.url, subprotocols=[SUBPROTOCOL], max_size=None, open_timeout=10
        ) as ws:
            by_id: dict[int, str] = {}
            while not self._stop.is_set():
                try:
                    message = await asyncio.wait_for(ws.recv(), 0.1)
                except TimeoutError:
                    continue
                except websockets.ConnectionClosed:  # the server stopped: the session ended
                    self.closed_by_server = True
                    return
                if isinstance(message, str):
                    await self._control(ws, json.loads(message), by_id)
                    continue
                if message[0] != MESSAGE_DATA:
                    continue
                sub, stamp = struct.unpack_from("<IQ", message, 1)
                payload = message[13:] if self.keep_payloads else b""
                topic = by_id[sub]
                self.received.messages.setdefault(topic, []).append(
                    (stamp, time.monotonic(), payload)
                )
                if self.delay_s:
                    await asyncio.sleep(self.delay_s)

    async def _control(self, ws, message: dict, by_id: dict[int, str]) -> None:
        if message.get("op") != "advertise":
            return
        new = []
        for channel in message["channels"]:
            self.received.channels[channel["topic"]] = channel
            by_id[channel["id"]] = channel["topic"]  # the channel id is the subscription id
            new.append({"id": channel["id"], "channelId": channel["id"]})
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
        self.subscribed.set()


def rate_hz(messages: list[tuple[int, float, bytes]]) -> float:
    """Messages per second of their own timestamps (the session clock)."""
    if len(messages) < 2:
        return 0.0
    span = (messages[-1][0] - messages[0][0]) / 1e9
    return (len(messages) - 1) / span if span > 0 else 0.0
