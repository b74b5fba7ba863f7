"""A load-cell amplifier that streams one ASCII reading per line over a serial port.

Timestamps: the host stamps each chunk of bytes on the session clock as it arrives
(`publish_time_ns`); the capture estimate (`log_time_ns`) subtracts the time the line's
bytes took on the wire at the configured baud rate. The amplifier's own conversion delay
and the USB adapter's latency timer are unknown one-way and not subtracted.
"""

import threading
import time
from collections.abc import Callable
from typing import Any

import serial

from rig.errors import NotConnectedError
from rig.loadcell.board_adc import FEATURES
from rig.loadcell.errors import (
    DISCONNECTED,
    OPEN_FAILED,
    STALLED,
    SUBSCRIBER_FAILED,
    TARE_TIMEOUT,
    LoadCellDisconnected,
    LoadCellError,
    LoadCellStalled,
)
from rig.loadcell.lines import LineSplitter, parse_reading
from rig.loadcell.tare import TareWindow
from rig.publisher import Publisher
from rig.samples import ForceReading, Sample

READ_TIMEOUT_S = 0.02  # how often the reader wakes to run the watchdog and see close()
BITS_PER_BYTE = 10  # 8N1: start, eight data bits, stop
JOIN_TIMEOUT_S = 1.0


class SerialLoadCell:
    """Publishes `/loadcell` from a line-based serial amplifier, in N.

    Args:
        port: the serial device; `/dev/serial/by-id/...` survives replugging.
        baud: the amplifier's baud rate.
        newtons_per_unit: calibration from the rig file: newtons per unit the amplifier
            prints; its sign makes tension positive.
        clock: the session clock (`now_ns()`), for receive times.
        rate_hz: the amplifier's configured output rate (channel metadata, `rig check`).
        stall_timeout_s: a fault when no valid reading came for this long.
        tare_samples: how many of the next readings `tare()` averages.
    """

    topic = "/loadcell"
    message_type = ForceReading
    features = FEATURES

    def __init__(
        self,
        port: str,
        baud: int,
        newtons_per_unit: float,
        clock,
        *,
        rate_hz: float = 100.0,
        stall_timeout_s: float = 0.5,
        tare_samples: int = 50,
    ) -> None:
        self.port, self.baud = port, baud
        self.newtons_per_unit = newtons_per_unit
        self.clock = clock
        self.rate_hz = rate_hz
        self.stall_timeout_s = stall_timeout_s
        self.tare_samples = tare_samples
        self.name = f"load-cell amplifier {port}"
        self.unit: str | None = None
        self._zero = 0.0
        self._publisher = Publisher()
        self._tare = TareWindow()
        self._fault: BaseException | None = None
        self._stop = threading.Event()
        self._stopped = threading.Event()
        self._thread: threading.Thread | None = None
        self._reset_counters()

    def _reset_counters(self) -> None:
        self.readings = 0
        self.malformed = 0
        self.last_malformed: bytes | None = None
        self._unit_seen = False
        self._first_rx_ns: int | None = None
        self._last_rx_ns: int | None = None
        self._last_valid_s = time.monotonic()

    # --- lifecycle -------------------------------------------------------------------

    def connect(self) -> None:
        """Open the port (exclusively) and start the reader thread."""
        if self._thread is not None:
            return
        try:
            port = serial.Serial(self.port, self.baud, timeout=READ_TIMEOUT_S, exclusive=True)
        except (serial.SerialException, OSError, ValueError) as e:
            raise LoadCellError(
                self.name,
                OPEN_FAILED,
                f"cannot open the port: {e}",
                "Is the amplifier plugged in (`ls /dev/serial/by-id`) and the port free?",
            ) from e
        port.reset_input_buffer()  # what waited in the buffer was measured before now
        self._reset_counters()
        self._fault = None
        self._stop.clear()
        self._stopped.clear()
        self._thread = threading.Thread(
            target=self._run, args=(port,), name=f"reader {self.name}", daemon=True
        )
        self._thread.start()

    def close(self) -> None:
        """Stop the reader and close the port."""
        if self._thread is None:
            return
        self._stop.set()
        self._thread.join(JOIN_TIMEOUT_S)
        self._thread = None
        self._publisher.clear()

    def __enter__(self) -> "SerialLoadCell":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- what callers use ------------------------------------------------------------

    def subscribe(self, callback: Callable[[Any], None]) -> Callable[[], None]:
        """Receive every reading on the reader thread; keep the callback short."""
        if self._thread is None:
            raise NotConnectedError(self.name)
        self.check()
        return self._publisher.subscribe(callback)

    def check(self) -> None:
        """Raise the reader's fault (stall, unplug, failing subscriber), if any."""
        if self._fault is not None:
            raise self._fault

    def wait_until_stopped(self, timeout_s: float) -> bool:
        """Block until the reader has stopped on a fault or close(); True if it has."""
        return self._stopped.wait(timeout_s)

    @property
    def taring(self) -> bool:
        return self._tare.active

    @property
    def tare_units(self) -> float:
        return self._zero

    def tare(self, samples: int | None = None, timeout_s: float | None = None) -> None:
        """Make the mean of the next readings the zero; block until it is set."""
        if self._thread is None:
            raise NotConnectedError(self.name)
        self.check()
        n = samples or self.tare_samples
        timeout = timeout_s if timeout_s is not None else 1.0 + 2 * n / self.rate_hz
        mean, got = self._tare.collect(n, timeout)
        self.check()
        if mean is None:
            raise LoadCellError(
                self.name,
                TARE_TIMEOUT,
                f"tare got {got} of {n} readings in {timeout:.1f} s",
                "Is the amplifier streaming? `rig check` shows its rate",
            )
        self._zero = mean

    @property
    def measured_rate_hz(self) -> float | None:
        first, last = self._first_rx_ns, self._last_rx_ns
        if first is None or last is None or last <= first or self.readings < 2:
            return None
        return (self.readings - 1) / ((last - first) / 1e9)

    def describe(self) -> str:
        rate = self.measured_rate_hz
        return (
            f"serial amplifier on {self.port} at {self.baud} baud: {self.readings} readings"
            f"{f' at {rate:.1f} Hz' if rate else ''}, unit {self.unit or 'none printed'}, "
            f"{self.newtons_per_unit:g} N per unit, zero {self._zero:g}, "
            f"{self.malformed} malformed lines"
        )

    # --- the reader thread -----------------------------------------------------------

    def _run(self, port: serial.Serial) -> None:
        try:
            self._read(port)
        except BaseException as e:  # noqa: BLE001 - stored and re-raised by check()
            self._fault = e
        finally:
            port.close()
            self._stopped.set()

    def _read(self, port: serial.Serial) -> None:
        splitter = LineSplitter()
        while not self._stop.is_set():
            try:
                data = port.read(max(1, port.in_waiting))
            except (serial.SerialException, OSError) as e:
                # pyserial: "device reports readiness to read but returned no data";
                # in_waiting: OSError(EIO) once the device is gone
                raise LoadCellDisconnected(
                    self.name,
                    DISCONNECTED,
                    f"the port failed: {e}",
                    "Is the amplifier still plugged in and powered? Plug it back in, then "
                    "close() and connect() again",
                ) from e
            received_ns = self.clock.now_ns()
            if data:
                lines, overlong = splitter.feed(data)
                self.malformed += overlong
                for line, end in lines:
                    self._handle(line, received_ns, len(data) - end + len(line) + 1)
            silent_s = time.monotonic() - self._last_valid_s
            if silent_s > self.stall_timeout_s:
                raise LoadCellStalled(
                    self.name,
                    STALLED,
                    f"no valid reading for {silent_s:.2f} s ({self.readings} so far, "
                    f"{self.malformed} malformed lines)",
                    f"Is the amplifier streaming continuously at {self.baud} baud? Check its "
                    "output mode and baud rate, then close() and connect() again",
                )

    def _handle(self, line: bytes, received_ns: int, bytes_since_line_start: int) -> None:
        parsed = parse_reading(line)
        if parsed is None or (self._unit_seen and parsed[1] != self.unit):
            # a unit that changes mid-stream means the calibration no longer applies
            self.malformed += 1
            self.last_malformed = line[:40]
            return
        value, unit = parsed
        if not self._unit_seen:
            self.unit, self._unit_seen = unit, True
        wire_ns = round(bytes_since_line_start * BITS_PER_BYTE * 1e9 / self.baud)
        self._tare.offer(value)
        reading = ForceReading(force_n=(value - self._zero) * self.newtons_per_unit)
        try:
            self._publisher.publish(Sample(self.topic, received_ns - wire_ns, received_ns, reading))
        except Exception as e:
            raise LoadCellError(
                self.name,
                SUBSCRIBER_FAILED,
                f"a subscriber of {self.topic} raised {e!r}; the load cell stopped",
                "Fix that subscriber, then close() and connect() again",
            ) from e
        self.readings += 1
        self._last_valid_s = time.monotonic()
        if self._first_rx_ns is None:
            self._first_rx_ns = received_ns
        self._last_rx_ns = received_ns
