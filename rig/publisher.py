"""Subscribers of a real streaming device, safe to change while its reader thread publishes."""

import threading
from collections.abc import Callable

from rig.samples import Sample

Callback = Callable[[Sample], None]


class Publisher:
    """The callbacks of one stream; `publish` runs them on the caller's (reader) thread."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._callbacks: tuple[Callback, ...] = ()

    def subscribe(self, callback: Callback) -> Callable[[], None]:
        """Add `callback`; return the function that removes it again."""
        with self._lock:
            self._callbacks = (*self._callbacks, callback)

        def unsubscribe() -> None:
            with self._lock:
                self._callbacks = tuple(c for c in self._callbacks if c is not callback)

        return unsubscribe

    @property
    def has_subscribers(self) -> bool:
        return bool(self._callbacks)

    def publish(self, sample: Sample) -> None:
        """Hand `sample` to every subscriber; an exception propagates to the reader."""
        # a snapshot: subscribing from inside a callback must not change this loop
        for callback in self._callbacks:
            callback(sample)

    def clear(self) -> None:
        with self._lock:
            self._callbacks = ()
