"""The lifecycle every streaming device shares: subscribers, a stored fault, a reader thread.

`StreamingDevice` is the part without a thread: the publisher, the connected state, the
fault kept for `check()`, `subscribe()` and `with`. A device whose samples arrive on
another device's thread (the load cell on the sensor board's bridge ADC) or from a
simulated world uses it as it is. `ThreadedDevice` adds one reader thread, the way
pyserial's `serial.threaded.ReaderThread` does it: the driver opens its transport (a
port, a capture, a socket), reads it once per turn of the loop and releases it; the
thread, its stop and join, and what it raised are kept here. Nothing a reader raises is
lost: it is stored, and `check()` raises it in the caller's thread.
"""

import threading
import time
from dataclasses import dataclass, field
from typing import ClassVar, Generic, TypeVar

from rig.errors import DeviceFault, NotConnectedError
from rig.interfaces import Subscriber, Unsubscribe
from rig.publisher import Publisher
from rig.samples import Sample

# How long close() waits for a reader thread to end. Every reader here wakes at least
# every 0.1 s (serial timeouts, cancel_read, socket timeouts), so a healthy one ends at
# once; this bounds only a reader stuck inside the OS, such as OpenCV's V4L2 backend in a
# select() that can last 10 s. Such a reader is left behind: it releases its transport
# itself when it wakes, and, told to stop, stores no fault. (pyserial's ReaderThread
# waits 2 s too.)
JOIN_TIMEOUT_S = 2.0

Transport = TypeVar("Transport")


class StreamingDevice:
    """Publisher, connected state, stored fault, `check()` and `with`, without a thread.

    A subclass names the device (`name`), declares its stream (`topic`, `message_type`,
    `features`, `rate_hz`) and implements `_open()` and `_close()`.
    """

    name: str = "device"
    topic: str = ""
    # the fault class a subscriber's exception becomes; None: it is kept as it is
    subscriber_fault: ClassVar[type[DeviceFault] | None] = None

    def __init__(self) -> None:
        self._publisher: Publisher[Sample] = Publisher()
        self._connected = False
        self._fault_lock = threading.Lock()
        self._fault: BaseException | None = None
        self._fault_monotonic_ns: int | None = None

    # --- the lifecycle ---------------------------------------------------------------

    def connect(self) -> None:
        """Open the device; a second call does nothing. A fault from before is cleared."""
        if self._connected:
            return
        self._clear_fault()
        self._open()
        self._connected = True

    def close(self) -> None:
        """Release the device and drop its subscribers; safe to call twice."""
        if not self._connected:
            return
        self._connected = False
        try:
            self._close()
        finally:
            self._publisher.clear()

    def __enter__(self):
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def connected(self) -> bool:
        return self._connected

    def _open(self) -> None:
        raise NotImplementedError

    def _close(self) -> None:
        """Release what `_open` took; nothing by default."""

    # --- faults ----------------------------------------------------------------------

    def check(self) -> None:
        """Raise the stored fault, if any; it stays until the device is connected again."""
        fault = self._fault
        if fault is not None:
            raise fault

    @property
    def fault(self) -> BaseException | None:
        """The stored fault (the first one, unless `_supersedes` lets a later one in)."""
        return self._fault

    @property
    def fault_monotonic_ns(self) -> int | None:
        """When the stored fault was stored, on `time.monotonic_ns()`."""
        return self._fault_monotonic_ns

    def _store_fault(self, fault: BaseException) -> bool:
        """Keep `fault` for `check()`; True if it was kept (the first one wins)."""
        with self._fault_lock:
            if self._fault is not None and not self._supersedes(fault, self._fault):
                return False
            self._fault, self._fault_monotonic_ns = fault, time.monotonic_ns()
            return True

    def _supersedes(self, new: BaseException, stored: BaseException) -> bool:
        """Whether `new` replaces the stored fault; never, unless a device says so."""
        return False

    def _clear_fault(self) -> None:
        with self._fault_lock:
            self._fault = self._fault_monotonic_ns = None

    def _fail(self, error: BaseException) -> None:
        """What a reader (or another device's thread calling in) raised: store it."""
        self._store_fault(error)

    # --- subscribers -----------------------------------------------------------------

    def subscribe(self, callback: Subscriber) -> Unsubscribe:
        """Call `callback(sample)` on the publishing thread for every sample; keep it short.

        Raises NotConnectedError before `connect()`, and the stored fault if there is one.
        """
        if not self._connected:
            raise NotConnectedError(self.name)
        self.check()
        return self._publisher.subscribe(callback)

    @property
    def has_subscribers(self) -> bool:
        return self._publisher.has_subscribers

    def _publish(self, sample: Sample) -> None:
        """Hand `sample` to every subscriber; one that raises stops this device."""
        try:
            self._publisher.publish(sample)
        except Exception as e:
            if self.subscriber_fault is None:
                raise
            raise self.subscriber_fault(
                self.name, f"a subscriber of {self.topic} raised {e!r}, so it stopped publishing"
            ) from e


@dataclass(eq=False)
class _Reader(Generic[Transport]):
    """One reader thread and the transport it owns: it releases the transport when it ends."""

    transport: Transport
    stop: threading.Event = field(default_factory=threading.Event)
    stopped: threading.Event = field(default_factory=threading.Event)
    # interrupting a read and releasing the transport never overlap
    lock: threading.Lock = field(default_factory=threading.Lock)
    released: bool = False
    thread: threading.Thread | None = None


class ThreadedDevice(StreamingDevice, Generic[Transport]):
    """A streaming device with one reader thread over its transport.

    The driver supplies `_open_transport()`, `_read_once(transport, stop)` (one turn of
    the reader's loop, called until `stop` is set or it raises) and `_release(transport)`,
    which runs on the reader thread as it ends; optionally `_interrupt(transport)`, to wake
    a read blocked when `close()` is called, and `_await_ready(transport)`, to wait for the
    device to speak before `connect()` returns. A reader that raises ends, and what it
    raised goes to `_fail` and from there to `check()`.
    """

    def __init__(self) -> None:
        super().__init__()
        self._reader: _Reader[Transport] | None = None

    def _open_transport(self) -> Transport:
        raise NotImplementedError

    def _read_once(self, transport: Transport, stop: threading.Event) -> None:
        raise NotImplementedError

    def _release(self, transport: Transport) -> None:
        raise NotImplementedError

    def _interrupt(self, transport: Transport) -> None:
        """Wake a read that blocks; nothing by default (the read times out by itself)."""

    def _await_ready(self, transport: Transport) -> None:
        """Wait until the device is ready; at once by default."""

    # --- the lifecycle ---------------------------------------------------------------

    def _open(self) -> None:
        self._start(self._open_transport())

    def _close(self) -> None:
        self._stop_reader()

    def _start(self, transport: Transport) -> None:
        """Read `transport` on a new reader thread; stop it again if it never gets ready."""
        self._clear_fault()
        reader = _Reader(transport)
        reader.thread = threading.Thread(
            target=self._run, args=(reader,), name=f"reader {self.name}", daemon=True
        )
        self._reader = reader
        reader.thread.start()
        try:
            self._await_ready(transport)
        except BaseException:
            self._stop_reader()
            raise

    def _stop_reader(self) -> None:
        """Tell the reader to stop, wake it, and wait for it (at most JOIN_TIMEOUT_S)."""
        reader = self._reader
        if reader is None or reader.thread is None:
            return
        reader.stop.set()
        with reader.lock:
            if not reader.released:
                self._interrupt(reader.transport)
        if reader.thread is not threading.current_thread():
            reader.thread.join(JOIN_TIMEOUT_S)

    def _stop_reading(self) -> None:
        """Tell the reader to stop after this turn, without waiting for it (from any thread)."""
        if self._reader is not None:
            self._reader.stop.set()

    @property
    def _transport(self) -> Transport | None:
        """The transport a running reader holds; None once it has been told to stop."""
        reader = self._reader
        if reader is None or reader.stop.is_set():
            return None
        return reader.transport

    @property
    def _reader_running(self) -> bool:
        """Whether a reader thread is still running (not stopped by a fault or a close)."""
        reader = self._reader
        return reader is not None and not reader.stopped.is_set()

    def wait_until_stopped(self, timeout_s: float) -> bool:
        """Block until the latest reader has ended (a fault, an end, close()); True if it has."""
        reader = self._reader
        return reader is None or reader.stopped.wait(timeout_s)

    # --- the reader thread -----------------------------------------------------------

    def _run(self, reader: _Reader[Transport]) -> None:
        try:
            while not reader.stop.is_set():
                self._read_once(reader.transport, reader.stop)
        except BaseException as e:
            if reader.stop.is_set():
                # closed (and maybe connected again, with a reader of its own): this is no
                # longer the device's fault to keep; threading.excepthook reports it
                raise
            self._fail(e)
        finally:
            try:
                with reader.lock:
                    reader.released = True
                    self._release(reader.transport)
            finally:
                reader.stopped.set()
