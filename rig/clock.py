"""The session clock of a real rig: the host's monotonic clock, zeroed at session start."""

import time


class MonotonicClock:
    """Integer nanoseconds since the clock was made, from `time.monotonic_ns()`."""

    runs_by_itself = True

    def __init__(self) -> None:
        self._origin = time.monotonic_ns()

    def now_ns(self) -> int:
        return time.monotonic_ns() - self._origin

    def to_session_ns(self, monotonic_ns: int) -> int:
        """A host monotonic timestamp (e.g. a receive time) on this session clock."""
        return monotonic_ns - self._origin

    def sleep_until(self, t_ns: int) -> None:
        delay = (t_ns - self.now_ns()) / 1e9
        if delay > 0:
            time.sleep(delay)
