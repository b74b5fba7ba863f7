"""The streaming-device helper: its lifecycle, its stored fault and its reader thread."""

import queue
import threading

import pytest

from rig import streaming
from rig.errors import DeviceFault, NotConnectedError
from rig.samples import Sample
from rig.streaming import StreamingDevice, ThreadedDevice

WAIT_S = 5.0


class FakeFault(DeviceFault):
    code = 42
    hint = "do the thing"


class FakeSubscriberFault(FakeFault):
    code = 43


class FakeRelay(StreamingDevice):
    """A thread-less device: the test publishes for it, as another device's thread would."""

    name = "fake relay"
    topic = "/fake"
    subscriber_fault = FakeSubscriberFault

    def __init__(self) -> None:
        super().__init__()
        self.opened = self.closed = 0

    def _open(self) -> None:
        self.opened += 1

    def _close(self) -> None:
        self.closed += 1

    def relay(self, value) -> None:
        try:
            self._publish(Sample(self.topic, 1, 1, value))
        except Exception as e:
            self._fail(e)


class FakeTransport:
    """What a reader reads: values the test puts in, or an exception to raise."""

    def __init__(self) -> None:
        self.items: queue.Queue = queue.Queue()
        self.released_on: threading.Thread | None = None
        self.interrupted = 0


class FakeReader(ThreadedDevice[FakeTransport]):
    name = "fake reader"
    topic = "/fake"

    def __init__(self, ready: bool = True) -> None:
        super().__init__()
        self.ready = ready
        self.transports: list[FakeTransport] = []

    def _open_transport(self) -> FakeTransport:
        self.transports.append(FakeTransport())
        return self.transports[-1]

    def _await_ready(self, transport: FakeTransport) -> None:
        if not self.ready:
            raise FakeFault(self.name, "it never spoke")

    def _read_once(self, transport: FakeTransport, stop: threading.Event) -> None:
        try:
            item = transport.items.get(timeout=0.01)
        except queue.Empty:
            return
        if isinstance(item, BaseException):
            raise item
        self._publish(Sample(self.topic, 1, 1, item))

    def _interrupt(self, transport: FakeTransport) -> None:
        transport.interrupted += 1

    def _release(self, transport: FakeTransport) -> None:
        transport.released_on = threading.current_thread()


def test_a_device_refuses_subscribers_until_connected_and_drops_them_on_close():
    relay = FakeRelay()
    with pytest.raises(NotConnectedError, match="fake relay"):
        relay.subscribe(print)
    got = []
    with relay:
        relay.connect()  # a second call does nothing
        relay.subscribe(got.append)
        relay.relay(1)
    relay.close()  # safe twice
    assert (relay.opened, relay.closed) == (1, 1)
    assert [s.payload for s in got] == [1] and not relay.has_subscribers


def test_the_first_fault_is_kept_raised_by_check_and_subscribe_and_cleared_by_connect():
    relay = FakeRelay()
    relay.connect()
    first, second = FakeFault(relay.name, "first"), FakeFault(relay.name, "second")
    assert relay._store_fault(first) and not relay._store_fault(second)
    for call in (relay.check, lambda: relay.subscribe(print)):
        with pytest.raises(FakeFault, match="first") as raised:
            call()
        assert raised.value is first and raised.value.code == 42
    assert relay.fault_monotonic_ns is not None
    relay.close()
    relay.connect()
    relay.check()
    assert relay.fault is None


def test_a_subscribers_exception_becomes_the_devices_fault_with_its_cause():
    relay = FakeRelay()
    relay.connect()
    relay.subscribe(lambda sample: 1 / 0)
    relay.relay(1)  # on "another device's thread": nothing is raised into it
    with pytest.raises(FakeSubscriberFault, match="/fake raised ZeroDivisionError") as raised:
        relay.check()
    assert isinstance(raised.value.__cause__, ZeroDivisionError)
    assert raised.value.hint == "do the thing"


def test_the_reader_publishes_and_close_stops_it_wakes_it_and_releases_on_its_thread():
    device = FakeReader()
    got = threading.Event()
    device.connect()
    device.subscribe(lambda sample: got.set())
    device.transports[0].items.put("a value")
    assert got.wait(WAIT_S)
    reader_thread = device._reader.thread
    device.close()
    transport = device.transports[0]
    assert not reader_thread.is_alive() and device.wait_until_stopped(0)
    assert transport.interrupted == 1 and transport.released_on is reader_thread


def test_what_a_reader_raises_is_stored_for_check_and_the_reader_ends():
    device = FakeReader()
    device.connect()
    device.transports[0].items.put(OSError("the port went away"))
    assert device.wait_until_stopped(WAIT_S)
    with pytest.raises(OSError, match="went away"):
        device.check()
    assert device.transports[0].released_on is not None
    device.close()
    device.connect()  # a new reader on a new transport, and no fault
    device.check()
    assert len(device.transports) == 2 and not device.wait_until_stopped(0)
    device.close()


def test_a_device_that_never_gets_ready_stops_its_reader_and_stays_unconnected():
    device = FakeReader(ready=False)
    with pytest.raises(FakeFault, match="never spoke"):
        device.connect()
    assert device.wait_until_stopped(WAIT_S) and not device.connected
    assert device.transports[0].released_on is not None
    with pytest.raises(NotConnectedError):
        device.subscribe(print)


def test_a_reader_told_to_stop_stores_nothing_but_its_exception_is_not_lost(monkeypatch):
    """A reader left behind by close() must not put a fault on the next connection."""
    seen = []
    monkeypatch.setattr(threading, "excepthook", seen.append)
    monkeypatch.setattr(streaming, "JOIN_TIMEOUT_S", 0.05)
    device = FakeReader()
    held, release = threading.Event(), threading.Event()

    def stuck_then_broken(sample):
        held.set()
        release.wait(WAIT_S)
        raise RuntimeError("raised after the close")

    device.connect()
    device.subscribe(stuck_then_broken)
    device.transports[0].items.put("hold the reader")
    assert held.wait(WAIT_S)
    old = device._reader
    device.close()  # the reader is held in a subscriber: close() gives up on it
    assert old.thread.is_alive()
    device.connect()
    release.set()
    old.thread.join(WAIT_S)
    device.check()  # the new connection has no fault
    assert [type(args.exc_value) for args in seen] == [RuntimeError]
    assert device.transports[0].released_on is old.thread
    device.close()
