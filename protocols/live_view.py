"""The live view of a session: what its trials record, served to Foxglove while it runs.

A `LiveView` is one more subscriber of the rig's streams, subscribed with the recorder
for each trial (so a simulated rig computes and draws exactly what it does without a
viewer, and a seed gives the same bytes), and of all the runner's /events, between
trials too. It serves the channels a trial file has (`recording_channels`), with their
schemas, through `acquisition.live.LiveServer`, whose own queues and sender thread keep
every viewer off the device threads, the runner and the recorder.
"""

from acquisition.live import DEFAULT_PORT, LiveServer, LiveStats
from protocols.recording import recording_channels

LAYOUT = "docs/foxglove/rig-layout.json"  # the rig's Foxglove layout, in the repository


class LiveView:
    """Serve a session's streams and events on 127.0.0.1:`port` (0: any free port)."""

    def __init__(self, rig, port: int = DEFAULT_PORT, extra=()) -> None:
        self.rig = rig
        channels = recording_channels(rig, extra)
        self.server = LiveServer(channels, port=port, name="rig-suite live view")
        self._unsubscribe: list = []

    def start(self) -> "LiveView":
        """Open the server: a viewer may connect before the rig does."""
        self.server.start()
        return self

    def attach(self, runner) -> None:
        """Take what `runner`'s trials record, while they record, and all its /events."""
        self.detach()
        self._unsubscribe = [
            runner.subscribe_events(self.server),
            runner.subscribe_recorded(self.server),
        ]

    def detach(self) -> None:
        for undo in self._unsubscribe:
            undo()
        self._unsubscribe = []

    def close(self) -> None:
        self.detach()
        self.server.close()

    @property
    def url(self) -> str:
        return self.server.url

    @property
    def port(self) -> int:
        return self.server.port

    def stats(self) -> LiveStats:
        return self.server.stats()


def live_port(live: "bool | int | None") -> int | None:
    """The port a session's `live` argument asks for: True is the default, None is none."""
    if live is None or live is False:
        return None
    if live is True:
        return DEFAULT_PORT
    if not 0 <= int(live) < 65536:
        from rig.errors import ConfigError

        raise ConfigError(f"a live view's port is 0 (any free port) to 65535, not {live}")
    return int(live)
