"""The Arduino Mega sensor board over USB serial: one reader thread, faults kept for `check()`."""

import threading
import time
from collections.abc import Callable, Mapping

import serial

from rig.board import protocol as wire
from rig.board.calibration import ImuCalibration
from rig.board.clockfit import ClockFit
from rig.board.faults import (
    BoardError,
    BoardNoHello,
    BoardProtocolMismatch,
    BoardReaderCrashed,
    BoardReset,
    BoardStalled,
    BoardUnplugged,
)
from rig.board.features import BOARD_FEATURES, LOADCELL_FEATURE
from rig.board.link import ARDUINO_MEGA_USB_IDS, open_port, open_with_backoff
from rig.board.sequence import SequenceTracker
from rig.board.stats import BoardStats
from rig.clock import MonotonicClock
from rig.errors import NotConnectedError
from rig.interfaces import Clock
from rig.publisher import Publisher
from rig.samples import BoardReading, Sample
from rig.streaming import ThreadedDevice

HEARTBEAT_NS = 100_000_000  # the firmware falls back to safe outputs after 500 ms of silence
HELLO_REQUEST_NS = 250_000_000
HELLO_ANSWER_NS = 1_000_000_000  # a HELLO this soon after a request answers it
# faults after which the reader thread has stopped: they replace a stored stall
_TERMINAL = (BoardUnplugged, BoardReaderCrashed)


class _PortGone(Exception):
    """The port failed under the reader thread (its cause is the real exception)."""

    def __init__(self, port: str) -> None:
        super().__init__(port)
        self.port = port


class ArduinoBoard(ThreadedDevice[serial.Serial]):
    """Publishes `/board` samples from the Mega: SI units, capture times on the session clock.

    Opening the port resets the Mega, so `connect()` waits for its HELLO. A reader thread
    deframes, checks every CRC (a damaged frame is counted, never used), counts lost
    frames from `seq`, maps `t_us` to the session clock with a lower-envelope fit, and
    watches for stalls. Faults are stored in `fault` and raised by `check()` until
    `reconnect()`. `close()` stops the heartbeat: the outputs fall to their safe state
    0.5 s later. `counters` are the typed counters behind `stats()`.
    """

    topic = "/board"
    message_type = BoardReading
    name = "Arduino sensor board"

    def __init__(
        self,
        port: str | None = None,
        *,
        clock: Clock | None = None,
        baud: int = wire.BAUD,
        rate_hz: float = 150.0,
        calibration: ImuCalibration | Mapping | None = None,
        usb_ids: tuple[str, ...] = (),
        has_loadcell: bool = False,
        hello_timeout_s: float = 3.0,
        stall_timeout_s: float = 0.1,
        reconnect_timeout_s: float = 10.0,
        latency_ns: int = wire.CAPTURE_TO_WIRE_NS,
    ) -> None:
        super().__init__()
        self.port = port
        self.usb_ids = tuple(usb_ids) or (ARDUINO_MEGA_USB_IDS if port is None else ())
        self.clock = clock if clock is not None else MonotonicClock()
        self.baud = baud
        self.rate_hz = rate_hz
        if not isinstance(calibration, ImuCalibration):
            calibration = ImuCalibration.from_dict(calibration)
        self.calibration = calibration
        self.features = BOARD_FEATURES + ((LOADCELL_FEATURE,) if has_loadcell else ())
        self.hello_timeout_s = hello_timeout_s
        self.stall_timeout_ns = round(stall_timeout_s * 1e9)
        self.reconnect_timeout_s = reconnect_timeout_s
        self.latency_ns = latency_ns
        self.counters = BoardStats()
        self.clock_fit = ClockFit()
        self.hello: wire.Hello | None = None
        self.status: wire.Status | None = None
        self._frame_publisher: Publisher[wire.SampleFrame] = Publisher()
        self._lock = threading.Lock()
        self._write_lock = threading.Lock()
        self._hello_seen = threading.Event()
        self._deframer = wire.Deframer()
        self._sequence = SequenceTracker(self.counters)
        self._outputs = 0

    # --- lifecycle ---------------------------------------------------------------------

    def reconnect(self) -> None:
        """Reopen the port (by path, else by USB id) with back-off and clear the fault.

        Subscribers stay subscribed: they go on receiving from the reopened port.
        """
        self._connected = False
        self._stop_reader()
        self.counters.reconnects += 1
        deadline = time.monotonic() + self.reconnect_timeout_s
        while True:
            left = max(0.0, deadline - time.monotonic())
            port = open_with_backoff(self.port, self.baud, self.usb_ids, left)
            try:
                self._start(port)
                break
            except (BoardNoHello, BoardUnplugged):
                if time.monotonic() >= deadline:
                    raise
        self._connected = True

    def stats(self) -> dict[str, int]:
        """What the reader counted since the driver was made (see `BoardStats`)."""
        return self.counters.as_dict()

    def describe(self) -> str:
        """The port, what the firmware said at boot and what the reader has counted."""
        where = self.port or f"a USB device {'/'.join(self.usb_ids)}"
        hello = self.hello
        if hello is None:
            return f"sensor board at {where}, not connected"
        c = self.counters
        return (
            f"sensor board at {where}: firmware {'.'.join(map(str, hello.version))} "
            f"(protocol {hello.protocol}), {bin(hello.imus_found).count('1')} of 3 IMUs, "
            f"{'a' if hello.has_loadcell else 'no'} bridge ADC, {hello.rate_hz:g} Hz; "
            f"{c.frames_ok} frames, {c.frames_lost} lost, {c.bad_frames} damaged"
        )

    # --- subscribers and outputs -------------------------------------------------------

    def subscribe_frames(self, callback: Callable[[wire.SampleFrame], None]) -> Callable[[], None]:
        """Call `callback(SampleFrame)` with the raw counts of every accepted sample."""
        if not self._connected:
            raise NotConnectedError(self.name)
        return self._frame_publisher.subscribe(callback)

    def set_output(self, bit: int, on: bool) -> None:
        """Switch one output (OUTPUT_VALVE, OUTPUT_MAGNET); repeated as the heartbeat."""
        if not self._connected:
            raise NotConnectedError(self.name)
        with self._lock:
            self._outputs = (self._outputs | bit) if on else (self._outputs & ~bit)
            bits = self._outputs
        port = self._transport
        try:
            if port is None:
                raise serial.SerialException("the port is closed (reconnecting?)")
            self._send(port, wire.SET_OUTPUTS, bits)
        except (serial.SerialException, OSError) as e:
            raise BoardUnplugged(f"cannot send the outputs' state: {e}") from e

    @property
    def outputs(self) -> int:
        """The outputs last commanded (the board confirms them in `status.outputs`)."""
        return self._outputs

    def _send(self, port: serial.Serial, kind: int, arg: int = 0) -> None:
        with self._write_lock:
            port.write(wire.encode(wire.pack_command(kind, arg)))

    # --- the reader (see rig.streaming.ThreadedDevice) ---------------------------------

    def _open_transport(self) -> serial.Serial:
        return open_port(self.port, self.baud, self.usb_ids)

    def _start(self, port: serial.Serial) -> None:
        port.reset_input_buffer()  # bytes from before the reset are not this session's
        self._deframer.clear()
        self.clock_fit.reset()
        self.hello = None
        self._hello_seen.clear()
        self._sequence.restart()
        self._last_valid_ns = time.monotonic_ns()
        self._bad_at_last_valid = self.counters.bad_frames
        self._stalled = False
        self._next_heartbeat_ns = 0
        self._next_hello_request_ns = 0
        self._hello_answer_until_ns = 0
        super()._start(port)

    def _await_ready(self, port: serial.Serial) -> None:
        if self._hello_seen.wait(self.hello_timeout_s) and self.fault is None:
            return
        if self.fault is not None:
            raise self.fault
        raise BoardNoHello(
            f"{port.port} opened but no HELLO came in {self.hello_timeout_s:g} s "
            f"({self.counters.bad_frames} damaged frames)"
        )

    def _interrupt(self, port: serial.Serial) -> None:
        port.cancel_read()

    def _release(self, port: serial.Serial) -> None:
        port.close()

    def _close(self) -> None:
        super()._close()
        self._frame_publisher.clear()

    def _read_once(self, port: serial.Serial, stop: threading.Event) -> None:
        data = self._read(port)
        now_ns = time.monotonic_ns()
        if data:
            t_rx = self.clock.now_ns()
            overlong = self._deframer.overlong
            for chunk in self._deframer.feed(data):
                self._handle(port, chunk, t_rx, now_ns)
            self.counters.cobs_errors += self._deframer.overlong - overlong
            self.counters.bytes_read += len(data)  # last: the bytes are accounted for
        self._watch(now_ns)
        if now_ns >= self._next_heartbeat_ns and self.hello is not None:
            self._next_heartbeat_ns = now_ns + HEARTBEAT_NS
            self._reader_send(port, wire.SET_OUTPUTS, self._outputs)

    def _fail(self, error: BaseException) -> None:
        if isinstance(error, _PortGone):
            self.counters.unplugs += 1
            fault: BoardError = BoardUnplugged(f"{error.port} went away: {error.__cause__}")
        else:  # a bug or a subscriber's error: kept for check(), not lost
            fault = BoardReaderCrashed(f"reader thread stopped: {error!r}")
            fault.__cause__ = error
        self._store_fault(fault)

    def _supersedes(self, new: BaseException, stored: BaseException) -> bool:
        return isinstance(stored, BoardStalled) and isinstance(new, _TERMINAL)

    @staticmethod
    def _read(port: serial.Serial) -> bytes:
        try:
            data = port.read(1)
            if data and port.in_waiting:
                data += port.read(port.in_waiting)
            return data
        except (serial.SerialException, OSError, TypeError) as e:
            # pyserial on unplug: "device reports readiness to read but returned no data";
            # in_waiting raises OSError(EIO)
            raise _PortGone(port.port) from e

    def _reader_send(self, port: serial.Serial, kind: int, arg: int = 0) -> None:
        try:
            self._send(port, kind, arg)
        except serial.SerialTimeoutException:
            pass  # the link is full: the next heartbeat tries again, the board waits 500 ms
        except (serial.SerialException, OSError) as e:
            raise _PortGone(port.port) from e

    def _watch(self, now_ns: int) -> None:
        if self.hello is None or self._stalled:
            return
        quiet_ns = now_ns - self._last_valid_ns
        if quiet_ns > self.stall_timeout_ns:
            self._stalled = True
            self.counters.stalls += 1
            bad = self.counters.bad_frames - self._bad_at_last_valid
            what = f"only damaged frames ({bad})" if bad else "no frame"
            self._store_fault(BoardStalled(f"{what} for {quiet_ns / 1e6:.0f} ms"))

    def _handle(self, port: serial.Serial, chunk: bytes, t_rx: int, now_ns: int) -> None:
        try:
            frame = wire.parse(wire.decode(chunk))
        except wire.CrcError:
            self.counters.crc_errors += 1
            old = wire.protocol1_hello(chunk)
            if old is not None:  # firmware from before the CRC-32: say so, not "damage"
                self._on_hello(old, now_ns)
            return
        except wire.MalformedFrame:
            self.counters.malformed += 1
            return
        except wire.FrameError:
            self.counters.cobs_errors += 1
            return
        if isinstance(frame, wire.SampleFrame):
            self._sample(port, frame, t_rx, now_ns)
        elif isinstance(frame, wire.Hello):
            self._on_hello(frame, now_ns)
        else:
            self.counters.statuses += 1
            self.status = frame

    def _on_hello(self, hello: wire.Hello, now_ns: int) -> None:
        self.counters.hellos += 1
        if hello.protocol != wire.PROTOCOL_VERSION:
            self._store_fault(
                BoardProtocolMismatch(
                    f"firmware speaks protocol {hello.protocol}, "
                    f"this driver {wire.PROTOCOL_VERSION}"
                )
            )
        if self.hello is not None and now_ns > self._hello_answer_until_ns:
            self._board_reset("a HELLO came while streaming")
        self.hello = hello
        # a (re)booted board is in its safe state: the heartbeat must not undo that
        self._outputs = hello.safe_outputs
        self._last_valid_ns = time.monotonic_ns()
        self._hello_seen.set()

    def _board_reset(self, why: str) -> None:
        self.counters.resets += 1
        self.clock_fit.reset()
        self._sequence.restart()
        self._store_fault(BoardReset(f"the board restarted: {why}"))

    def _sample(self, port: serial.Serial, frame: wire.SampleFrame, t_rx: int, now_ns: int) -> None:
        if self.hello is None:
            # streaming but no HELLO: a board whose reset-on-open is disabled; ask for one
            if now_ns >= self._next_hello_request_ns:
                self._next_hello_request_ns = now_ns + HELLO_REQUEST_NS
                self._hello_answer_until_ns = now_ns + HELLO_ANSWER_NS
                self._reader_send(port, wire.HELLO_REQUEST)
            return
        verdict = self._sequence.verdict(frame)
        if verdict == "repeat":
            self.counters.malformed += 1  # a frame sent twice is never published twice
            return
        if verdict == "reset":
            self._board_reset(f"seq jumped back to {frame.seq}")
            self._sequence.verdict(frame)  # the first frame of the new boot
        self._last_valid_ns = now_ns
        self._bad_at_last_valid = self.counters.bad_frames
        self._stalled = False
        stats = self.counters
        stats.frames_ok += 1
        flags = frame.flags
        if flags:
            stats.imu_failures += sum(bool(flags & bit) for bit in wire.FLAG_IMU_FAILED)
            stats.loop_overruns += bool(flags & wire.FLAG_LOOP_OVERRUN)
            stats.skipped_ticks += bool(flags & wire.FLAG_FRAME_SKIPPED)
        host_ns = self.clock_fit.update(frame.t_us, t_rx)
        log_ns = min(host_ns - self.latency_ns, t_rx)  # captured before it was received
        sample = Sample(self.topic, log_ns, t_rx, self._reading(frame))
        self._frame_publisher.publish(frame)
        self._publish(sample)

    def _reading(self, frame: wire.SampleFrame) -> BoardReading:
        accel, gyro = self.calibration.to_si(frame.imu)
        ir, tension, tactile = frame.adc
        return BoardReading(
            seq=frame.seq,
            device_time_us=frame.t_us,
            accel=accel,
            gyro=gyro,
            ir=ir,
            tension=tension,
            tactile=tactile,
            flags=frame.flags,
            loadcell_counts=frame.loadcell,
        )
