"""The console's view of the streams: the last few seconds of five numbers, and rates.

`LiveTraces` subscribes to every stream of the rig. It is called on the devices'
threads, so each sample costs a lock and a few deque appends, never more; the console
copies what it draws from its timer on the main thread.
"""

import math
import threading
from collections import deque

from rig.samples import BoardReading, ForceReading

# name -> (label, unit); the order is the order on screen
TRACES = {
    "tension": ("tension", "counts"),
    "loadcell": ("load cell", "N"),
    "ir": ("IR", "counts"),
    "tactile": ("tactile", "counts"),
    "imu": ("IMU |a| finger", "m/s²"),
}
RATE_WINDOW = 64  # samples per topic the achieved rate is measured over
STALE_NS = 1_000_000_000  # a topic silent this long shows a rate of 0


class LiveTraces:
    """Thread-safe ring buffers of the traces the console draws."""

    def __init__(self, seconds: float = 5.0, rate_hz: float = 150.0) -> None:
        self.seconds = seconds
        length = max(2, int(seconds * rate_hz))
        self._lock = threading.Lock()
        self._traces: dict[str, deque[float]] = {name: deque(maxlen=length) for name in TRACES}
        self._times: dict[str, deque] = {}
        self._counts: dict[str, int] = {}

    def attach(self, streams):
        """Subscribe to `streams`; returns the function that unsubscribes again."""
        undo = [s.subscribe(self) for s in streams]
        return lambda: [u() for u in undo]

    def __call__(self, sample) -> None:
        p = sample.payload
        with self._lock:
            times = self._times.get(sample.topic)
            if times is None:
                times = self._times[sample.topic] = deque(maxlen=RATE_WINDOW)
                self._counts[sample.topic] = 0
            times.append(sample.publish_time_ns)
            self._counts[sample.topic] += 1
            if type(p) is BoardReading:
                t = self._traces
                t["tension"].append(p.tension)
                t["ir"].append(p.ir)
                t["tactile"].append(p.tactile)
                a = p.accel[0]
                t["imu"].append(math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]))
            elif type(p) is ForceReading:
                self._traces["loadcell"].append(p.force_n)

    def snapshot(self) -> dict[str, list[float]]:
        """A copy of every trace, oldest sample first."""
        with self._lock:
            return {name: list(values) for name, values in self._traces.items()}

    def rates(self, now_ns: int) -> dict[str, float]:
        """Achieved rate per topic over its last samples, on the session clock."""
        out = {}
        with self._lock:
            for topic, times in self._times.items():
                span = times[-1] - times[0]
                fresh = now_ns - times[-1] < STALE_NS
                out[topic] = (len(times) - 1) / (span / 1e9) if fresh and span > 0 else 0.0
        return out

    def counts(self) -> dict[str, int]:
        with self._lock:
            return dict(self._counts)
