"""Capture times of frames on the session clock, and the frames missing between them.

`CAP_PROP_POS_MSEC` means different things per source:

- V4L2 camera: the kernel's buffer timestamp, taken when the driver received the frame's
  first USB packet, on CLOCK_MONOTONIC (uvcvideo sets V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC).
  Python's `time.monotonic_ns()` reads the same clock, so the session time of a frame is
  `monotonic_to_session(pos_msec × 10⁶)`; `MonotonicClock.to_session_ns` is that map. A
  driver on another clock shows up at once as a capture time after its receive time or
  far before it; then the frames are stamped with their receive time and `describe()`
  says so.
- Video file: the frame's presentation time from the start of the file. The session time
  is the receive time of the first frame plus that offset, so a replay keeps the file's
  own spacing whether it is paced or read as fast as possible.
"""

from collections.abc import Callable

KERNEL = "kernel buffer time (CLOCK_MONOTONIC)"
FILE = "file presentation time"
RECEIVE = "host receive time (the driver's timestamps are not on CLOCK_MONOTONIC)"
# a frame waits at most a few buffers (4 × 33 ms) before the reader takes it
_MAX_QUEUED_NS = 1_000_000_000
_MAX_AHEAD_NS = 1_000_000


class CaptureClock:
    """Turns a frame's `CAP_PROP_POS_MSEC` into a capture time on the session clock."""

    def __init__(self, is_file: bool, monotonic_to_session: Callable[[int], int]) -> None:
        self._is_file = is_file
        self._to_session = monotonic_to_session
        self._file_origin_ns: int | None = None
        self._judged = is_file
        self.source = FILE if is_file else KERNEL

    def capture_ns(self, pos_msec: float, received_ns: int) -> int:
        pos_ns = round(pos_msec * 1e6)
        if self._is_file:
            if self._file_origin_ns is None:
                self._file_origin_ns = received_ns - pos_ns
            return self._file_origin_ns + pos_ns
        if self.source == RECEIVE:
            return received_ns
        t_ns = self._to_session(pos_ns)
        if not self._judged:
            # judged on the first frame only: a later frame that waited long is still real
            self._judged = True
            if not received_ns - _MAX_QUEUED_NS <= t_ns <= received_ns + _MAX_AHEAD_NS:
                self.source = RECEIVE
                return received_ns
        return t_ns


class FrameTimeline:
    """Counts frames missing from gaps of more than 1.5 frame periods between capture times."""

    def __init__(self, fps: float) -> None:
        self.period_ns = 1e9 / fps
        self.first_ns: int | None = None
        self.last_ns: int | None = None
        self.frames = 0
        self.missing = 0

    def add(self, t_ns: int) -> int:
        """Record a frame captured at `t_ns`; return how many frames the gap before it lost."""
        lost = 0
        if self.last_ns is not None:
            gap = t_ns - self.last_ns
            if gap > 1.5 * self.period_ns:
                lost = max(1, round(gap / self.period_ns) - 1)
        else:
            self.first_ns = t_ns
        self.last_ns = t_ns
        self.frames += 1
        self.missing += lost
        return lost

    @property
    def measured_fps(self) -> float | None:
        """Delivered frames per second of capture time; missing frames lower it."""
        if self.first_ns is None or self.last_ns is None or self.last_ns <= self.first_ns:
            return None
        return (self.frames - 1) / ((self.last_ns - self.first_ns) / 1e9)
