"""Subscribers of a real streaming device, safe to change while its reader thread publishes."""

import threading
from collections.abc import Callable
from typing import Generic, TypeVar

from rig.samples import Sample

Item = TypeVar("Item")
Callback = Callable[[Sample], None]


class Publisher(Generic[Item]):
    """The callbacks of one stream; `publish` runs them on the caller's (reader) thread.

    What it hands out is a `Sample`, unless a driver publishes something of its own (the
    sensor board's raw frames): `Publisher[SampleFrame]()`.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._callbacks: tuple[Callable[[Item], None], ...] = ()

    def subscribe(self, callback: Callable[[Item], None]) -> Callable[[], None]:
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

    def publish(self, item: Item) -> None:
        """Hand `item` to every subscriber; an exception propagates to the reader."""
        # a snapshot: subscribing from inside a callback must not change this loop
        for callback in self._callbacks:
            callback(item)

    def clear(self) -> None:
        with self._lock:
            self._callbacks = ()
