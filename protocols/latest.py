"""The newest sample of every topic, for plans that react to what the rig measures."""

import threading

from rig.samples import Sample


class LatestSamples:
    """A subscriber that keeps the last sample per topic; called on the devices' threads."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._latest: dict[str, Sample] = {}

    def __call__(self, sample: Sample) -> None:
        with self._lock:
            self._latest[sample.topic] = sample

    def get(self, topic: str) -> Sample | None:
        with self._lock:
            return self._latest.get(topic)

    def clear(self) -> None:
        with self._lock:
            self._latest.clear()
