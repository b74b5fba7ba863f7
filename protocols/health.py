"""What the runner checks on every tick: device faults, stalled streams, the recording.

A device's reader thread that catches an exception stores it; its `check()` re-raises
it. A stream that stops publishing raises nothing at all, so a watchdog compares each
topic's last receive time with the session clock. The recorder's own failure (a full
disk in its writer thread) is kept by `RecordingSink` instead of being raised into a
device thread, and re-raised here.
"""

from protocols.outcome import TrialTally
from rig.assembly import Rig
from rig.errors import DeviceError, RecordingError


class StreamStalled(DeviceError):
    """A device stopped publishing while a trial was recording."""

    def __init__(self, device: str, topic: str, silent_s: float) -> None:
        super().__init__(
            device,
            0,
            f"no {topic} sample for {silent_s:.2f} s: the device stopped streaming",
            "check its cable and power, then resume the session",
        )
        self.topic = topic


class RecordingSink:
    """Feeds one recorder from the device threads; a failure is kept for the runner."""

    __slots__ = ("recorder", "error")

    def __init__(self, recorder) -> None:
        self.recorder = recorder
        self.error: RecordingError | None = None

    def __call__(self, sample) -> None:
        if self.error is not None:
            return
        try:
            self.recorder.put(sample)
        except RecordingError as e:
            self.error = e


class HealthCheck:
    """Raises the first problem of the rig or the recording; call it every tick."""

    def __init__(self, rig: Rig, stall_timeout_s: float) -> None:
        self._rig = rig
        self._streams = rig.streams
        self._stall_ns = int(stall_timeout_s * 1e9)
        self._tally: TrialTally | None = None
        self._sink: RecordingSink | None = None
        self._since_ns = 0

    def watch(self, tally: TrialTally, sink: RecordingSink, since_ns: int) -> None:
        """Start watching a trial's streams and recording (from `since_ns`, session time)."""
        self._tally, self._sink, self._since_ns = tally, sink, since_ns

    def unwatch(self) -> None:
        self._tally = self._sink = None

    def __call__(self, now_ns: int) -> None:
        self._rig.check()
        if self._sink is not None and self._sink.error is not None:
            raise self._sink.error
        if self._tally is None:
            return
        last = self._tally.last_seen_ns
        for stream in self._streams:
            seen = last.get(stream.topic, self._since_ns)
            if now_ns - seen > self._stall_ns:
                raise StreamStalled(stream.name, stream.topic, (now_ns - seen) / 1e9)
