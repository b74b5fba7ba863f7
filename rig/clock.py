"""The session clock of a real rig: the host's monotonic clock, zeroed at session start.

A resumed session's clock starts where its recordings ended (`start_ns`), so that the
trials it adds come after every earlier one on the session clock.
"""

import time


class MonotonicClock:
    """Nanoseconds since the clock was made, plus `start_ns`, from `time.monotonic_ns()`."""

    runs_by_itself = True

    def __init__(self, start_ns: int = 0) -> None:
        self._origin = time.monotonic_ns() - start_ns

    def now_ns(self) -> int:
        return time.monotonic_ns() - self._origin

    def to_session_ns(self, monotonic_ns: int) -> int:
        """A host monotonic timestamp (e.g. a receive time) on this session clock."""
        return monotonic_ns - self._origin

    def sleep_until(self, t_ns: int) -> None:
        delay = (t_ns - self.now_ns()) / 1e9
        if delay > 0:
            time.sleep(delay)
