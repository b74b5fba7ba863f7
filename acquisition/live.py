"""Serve samples live over the Foxglove WebSocket protocol, never holding up who feeds them.

`LiveServer` is a sibling of the trial recorder: it takes the same `ChannelSpec`s (so a
viewer gets the schemas the trial files have) and the same `Sample`s, and serves them
with foxglove-sdk's WebSocket server on 127.0.0.1. Feeding it costs a device thread a
set lookup while no viewer subscribes to the topic and a deque append while one does:
a sender thread of its own encodes and hands the messages to the server. When the
sender falls behind, each topic keeps only its newest `queue_capacity` samples; the
older ones are dropped and counted (`dropped`). A client slower than the server loses
the oldest messages of the server's own per-client backlog. Nothing here ever blocks.
"""

import threading
import time
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from acquisition.channels import ChannelSpec
from rig.errors import RigError
from rig.samples import Sample

if TYPE_CHECKING:
    import foxglove
    from foxglove.websocket import ServerListener

HOST = "127.0.0.1"
DEFAULT_PORT = 8765
SUBPROTOCOL = "foxglove.sdk.v1"  # what foxglove-sdk's server speaks (Foxglove's app does too)
IDLE_S = 0.01  # how long the sender sleeps when every queue is empty (a viewer's latency)
STOP_WAIT_S = 0.5  # how long closing waits for the server to stop before going on


class LiveViewError(RigError):
    """The live view's server could not start (the port is taken, say)."""


@dataclass
class LiveStats:
    """Per topic: samples sent to the server, and dropped because the sender fell behind."""

    sent: dict[str, int] = field(default_factory=dict)
    dropped: dict[str, int] = field(default_factory=dict)


class LiveServer:
    """A Foxglove WebSocket server of `channels` on `host:port` (port 0: any free one).

    Use it as a context manager or call `start()` and `close()`; `put(sample)` from any
    thread. Topics can be added while it runs (`advertise`).
    """

    def __init__(
        self,
        channels: Iterable[ChannelSpec],
        port: int = DEFAULT_PORT,
        host: str = HOST,
        name: str = "rig-suite",
    ) -> None:
        self.host, self.name = host, name
        self._port = port
        self._specs: dict[str, ChannelSpec] = {}
        self._channels: dict[str, foxglove.Channel] = {}
        self._queues: dict[str, deque] = {}
        self._wanted: set[str] = set()  # topics some client subscribes to
        self._subscribers: dict[str, int] = {}
        self._lock = threading.Lock()
        self._stats = LiveStats()
        self._server: foxglove.WebSocketServer | None = None
        self._context: foxglove.Context | None = None
        self._thread: threading.Thread | None = None
        self._closing = threading.Event()
        self._watched = threading.Event()  # set while some client subscribes to a topic
        self._error: BaseException | None = None
        self._pending = list(channels)

    # --- lifecycle -------------------------------------------------------------------

    def start(self) -> "LiveServer":
        """Open the server and start the sender thread."""
        import foxglove

        self._context = foxglove.Context()
        self.advertise(self._pending)
        try:
            self._server = foxglove.start_server(
                name=self.name,
                host=self.host,
                port=self._port,
                context=self._context,
                server_listener=_listener(self),
            )
        except Exception as e:  # foxglove raises its own error type for a port in use
            self.close()
            raise LiveViewError(
                f"the live view cannot listen on {self.host}:{self._port} ({e}); "
                "choose another port (0 takes any free one)"
            ) from None
        self._thread = threading.Thread(target=self._send, name="live view", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the sender and the server; what is still queued is dropped (counted)."""
        self._closing.set()
        self._watched.set()  # wake the sender so that it sees it is closing
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        with self._lock:
            for topic, queue in self._queues.items():
                self._stats.dropped[topic] += len(queue)
                queue.clear()
        server, self._server = self._server, None
        if server is not None:
            # stopping waits for each client's close handshake, which a slow viewer answers
            # only after reading what it has buffered (seconds): the session does not wait
            stopper = threading.Thread(target=server.stop, name="live view stop", daemon=True)
            stopper.start()
            stopper.join(STOP_WAIT_S)
        for channel in self._channels.values():
            channel.close()
        self._channels.clear()

    def __enter__(self) -> "LiveServer":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def port(self) -> int:
        if self._server is not None:
            self._port = self._server.port  # the one a port 0 got
        return self._port

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    # --- channels --------------------------------------------------------------------

    def advertise(self, specs: Iterable[ChannelSpec]) -> None:
        """Serve these topics too (a topic already served keeps its channel)."""
        import foxglove

        if self._context is None:
            self._pending.extend(specs)
            return
        for spec in specs:
            if spec.topic in self._channels:
                continue
            schema = foxglove.Schema(
                name=spec.schema_name, encoding=spec.schema_encoding, data=spec.schema_data
            )
            self._channels[spec.topic] = foxglove.Channel(
                spec.topic,
                schema=schema,
                message_encoding=spec.message_encoding,
                context=self._context,
                metadata=dict(spec.metadata),
            )
            self._specs[spec.topic] = spec
            self._queues[spec.topic] = deque(maxlen=spec.queue_capacity)
            self._stats.sent.setdefault(spec.topic, 0)
            self._stats.dropped.setdefault(spec.topic, 0)

    @property
    def topics(self) -> list[str]:
        return list(self._channels)

    # --- feeding ---------------------------------------------------------------------

    def put(self, sample: Sample) -> None:
        """Queue `sample` for the viewers; returns at once, whatever they do."""
        if sample.topic not in self._wanted:
            return  # nobody watches this topic: not even a copy
        queue = self._queues[sample.topic]
        if len(queue) == queue.maxlen:  # the oldest one goes: a viewer wants the newest
            with self._lock:
                self._stats.dropped[sample.topic] += 1
        queue.append(sample)

    __call__ = put  # a stream's subscriber

    def stats(self) -> LiveStats:
        with self._lock:
            return LiveStats(dict(self._stats.sent), dict(self._stats.dropped))

    def check(self) -> None:
        """Raise what stopped the sender thread, if anything did."""
        if self._error is not None:
            raise LiveViewError(f"the live view stopped: {self._error!r}") from self._error

    def _send(self) -> None:
        try:
            while not self._closing.is_set():
                busy = False
                for topic, queue in list(self._queues.items()):
                    channel, spec = self._channels.get(topic), self._specs[topic]
                    count = 0
                    while queue:
                        sample = queue.popleft()
                        if channel is not None:
                            data = spec.encode(sample.payload, sample.log_time_ns)
                            channel.log(data, log_time=sample.log_time_ns)
                        count += 1
                    if count:
                        busy = True
                        with self._lock:
                            self._stats.sent[topic] += count
                if self._wanted:  # a batch every IDLE_S: the feeders keep the GIL meanwhile
                    time.sleep(IDLE_S)
                elif not busy:  # nobody watches: sleep until someone subscribes (or it closes)
                    self._watched.wait(IDLE_S * 50)
        except BaseException as e:  # kept for check(); the recording goes on without us
            self._error = e

    # --- what the server tells us ----------------------------------------------------

    def _subscribed(self, topic: str, delta: int) -> None:
        with self._lock:
            n = self._subscribers.get(topic, 0) + delta
            self._subscribers[topic] = max(0, n)
            wanted = {t for t, k in self._subscribers.items() if k > 0}
        self._wanted = wanted  # one assignment: readers see the old set or the new one
        if wanted:
            self._watched.set()
        else:
            self._watched.clear()


def _listener(live: LiveServer) -> "ServerListener":
    """foxglove's server listener: which topics have subscribers (called on its thread)."""
    from foxglove.websocket import ServerListener

    class _Listener(ServerListener):  # the protocol's other callbacks do nothing
        def on_subscribe(self, client, channel) -> None:
            live._subscribed(channel.topic, +1)

        def on_unsubscribe(self, client, channel) -> None:
            live._subscribed(channel.topic, -1)

    return _Listener()
