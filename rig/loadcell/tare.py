"""Taring: the mean of the next N raw readings becomes the zero."""

import threading


class TareWindow:
    """Collects raw readings from a reader thread while another thread waits for the mean."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._wanted = 0
        self._values: list[float] = []

    @property
    def active(self) -> bool:
        return self._wanted > 0

    def offer(self, value: float) -> None:
        """Called by the reader for every valid raw reading."""
        if not self._wanted:
            return
        with self._cond:
            if len(self._values) < self._wanted:
                self._values.append(value)
                if len(self._values) == self._wanted:
                    self._cond.notify_all()

    def collect(self, n: int, timeout_s: float) -> tuple[float | None, int]:
        """The mean of the next `n` readings (None if too few came in time) and how many came."""
        with self._cond:
            self._values, self._wanted = [], n
            try:
                self._cond.wait_for(lambda: len(self._values) >= n, timeout_s)
                got = len(self._values)
                mean = sum(self._values) / n if got >= n else None
            finally:
                self._wanted = 0
        return mean, got
