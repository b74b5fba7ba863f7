"""A load-cell amplifier that streams one ASCII reading per line over a serial port.

Timestamps: the host stamps each chunk of bytes on the session clock as it arrives
(`publish_time_ns`); the capture estimate (`log_time_ns`) subtracts the time the line's
bytes took on the wire at the configured baud rate. The amplifier's own conversion delay
and the USB adapter's latency timer are unknown one-way and not subtracted.
"""

import threading
import time

import serial

from rig.interfaces import Clock
from rig.loadcell.base import TaredLoadCell
from rig.loadcell.errors import LoadCellDisconnected, LoadCellOpenFailed, LoadCellStalled
from rig.loadcell.lines import LineSplitter, parse_reading
from rig.samples import ForceReading, Sample
from rig.streaming import ThreadedDevice

READ_TIMEOUT_S = 0.02  # how often the reader wakes to run the watchdog and see close()
BITS_PER_BYTE = 10  # 8N1: start, eight data bits, stop


class SerialLoadCell(TaredLoadCell, ThreadedDevice[serial.Serial]):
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

    def __init__(
        self,
        port: str,
        baud: int,
        newtons_per_unit: float,
        clock: Clock,
        *,
        rate_hz: float = 100.0,
        stall_timeout_s: float = 0.5,
        tare_samples: int = 50,
    ) -> None:
        super().__init__(tare_samples)
        self.port, self.baud = port, baud
        self.newtons_per_unit = newtons_per_unit
        self.clock = clock
        self.rate_hz = rate_hz
        self.stall_timeout_s = stall_timeout_s
        self.name = f"load-cell amplifier {port}"
        self.unit: str | None = None
        # counted since the driver was made
        self.readings = 0
        self.malformed = 0
        self.last_malformed: bytes | None = None
        self._start_connection()

    def _start_connection(self) -> None:
        self._splitter = LineSplitter()
        self._unit_seen = False
        self._connection_readings = 0
        self._first_rx_ns: int | None = None
        self._last_rx_ns: int | None = None
        self._last_valid_s = time.monotonic()

    # --- what callers use ------------------------------------------------------------

    @property
    def tare_units(self) -> float:
        return self._zero

    @property
    def measured_rate_hz(self) -> float | None:
        """Readings per second of receive time since connecting (None before 2)."""
        first, last, n = self._first_rx_ns, self._last_rx_ns, self._connection_readings
        if first is None or last is None or last <= first or n < 2:
            return None
        return (n - 1) / ((last - first) / 1e9)

    def stats(self) -> dict[str, int]:
        """Readings published, and lines that were not a reading in the amplifier's unit."""
        return {"readings": self.readings, "malformed": self.malformed}

    def describe(self) -> str:
        rate = self.measured_rate_hz
        return (
            f"serial amplifier on {self.port} at {self.baud} baud: {self.readings} readings"
            f"{f' at {rate:.1f} Hz' if rate else ''}, unit {self.unit or 'none printed'}, "
            f"{self.newtons_per_unit:g} N per unit, zero {self._zero:g}, "
            f"{self.malformed} malformed lines"
        )

    # --- the reader (see rig.streaming.ThreadedDevice) -------------------------------

    def _open_transport(self) -> serial.Serial:
        """Open the port exclusively; what waited in its buffer was measured before now."""
        try:
            port = serial.Serial(self.port, self.baud, timeout=READ_TIMEOUT_S, exclusive=True)
        except (serial.SerialException, OSError, ValueError) as e:
            raise LoadCellOpenFailed(self.name, f"cannot open the port: {e}") from e
        port.reset_input_buffer()
        self._start_connection()
        return port

    def _release(self, port: serial.Serial) -> None:
        port.close()

    def _read_once(self, port: serial.Serial, stop: threading.Event) -> None:
        try:
            data = port.read(max(1, port.in_waiting))
        except (serial.SerialException, OSError) as e:
            # pyserial: "device reports readiness to read but returned no data";
            # in_waiting: OSError(EIO) once the device is gone
            raise LoadCellDisconnected(self.name, f"the port failed: {e}") from e
        received_ns = self.clock.now_ns()
        if data:
            lines, overlong = self._splitter.feed(data)
            self.malformed += overlong
            for line, end in lines:
                self._handle(line, received_ns, len(data) - end + len(line) + 1)
        silent_s = time.monotonic() - self._last_valid_s
        if silent_s > self.stall_timeout_s:
            raise LoadCellStalled(
                self.name,
                f"no valid reading for {silent_s:.2f} s ({self.readings} so far, "
                f"{self.malformed} malformed lines)",
                f"Is the amplifier streaming continuously at {self.baud} baud? Check its "
                "output mode and baud rate, then resume the session",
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
        self._publish(Sample(self.topic, received_ns - wire_ns, received_ns, reading))
        self.readings += 1
        self._connection_readings += 1
        self._last_valid_s = time.monotonic()
        if self._first_rx_ns is None:
            self._first_rx_ns = received_ns
        self._last_rx_ns = received_ns
