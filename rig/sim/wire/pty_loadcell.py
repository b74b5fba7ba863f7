"""A line-based serial load-cell amplifier on a pty, for the real `SerialLoadCell` driver.

The simulator writes one ASCII reading per line into the pty's master at a steady rate;
the driver opens the slave (`port`) through pyserial exactly as it opens a USB adapter.
Faults on demand: garbage lines, a stall (the amplifier goes quiet), and an unplug
(the master closes, so the driver's reads fail as on a pulled cable).

    python -m rig.sim.wire.pty_loadcell --rate 100 --amplitude 2

prints the port to give as `[loadcell] port` and runs until Ctrl-C.
"""

import argparse
import math
import os
import threading
import time
import tty
from collections.abc import Callable

MAX_PENDING_BYTES = 4096  # like a real amplifier: with nobody reading, lines are lost
UNPLUG_TIMEOUT_S = 2.0


class SimSerialAmplifier:
    """Streams `line_format.format(value(t))` lines into a pty at `rate_hz`."""

    def __init__(
        self,
        rate_hz: float = 100.0,
        value: Callable[[float], float] = lambda t: 0.0,
        line_format: str = "{:+09.3f}\r\n",
    ) -> None:
        self.rate_hz = rate_hz
        self.value = value
        self.line_format = line_format
        self.lines_sent = 0
        self.garbage_sent = 0
        self.lines_dropped = 0
        self._master: int | None = None
        self._slave: int | None = None
        self.port = ""
        self._garbage: list[bytes] = []
        self._lock = threading.Lock()
        self._pending = bytearray()
        self._running = threading.Event()  # cleared while stalled
        self._stop = threading.Event()
        self._unplug = threading.Event()
        self._unplugged = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> "SimSerialAmplifier":
        """Open the pty and start writing; `port` is then the path for the driver."""
        if self._thread is not None:
            return self
        self._master, self._slave = os.openpty()
        # raw: no echo of what the master writes, no newline translation
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.port = os.ttyname(self._slave)
        self._running.set()
        self._thread = threading.Thread(target=self._run, name="sim amplifier", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        self._running.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        self._close_fds()

    def __enter__(self) -> "SimSerialAmplifier":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    # --- fault injection -------------------------------------------------------------

    def send_garbage(self, *lines: bytes) -> None:
        """Write these raw lines (newline added) before the next reading."""
        with self._lock:
            self._garbage.extend(line + b"\r\n" for line in lines)

    def stall(self) -> None:
        """Go quiet, as an amplifier that hangs or leaves streaming mode."""
        self._running.clear()

    def resume(self) -> None:
        self._running.set()

    def unplug(self) -> None:
        """Close the pty as a pulled cable would; returns once it is closed."""
        self._unplug.set()
        self._running.set()
        if not self._unplugged.wait(UNPLUG_TIMEOUT_S):
            raise RuntimeError("the simulated amplifier's writer did not stop")

    # --- the writer thread -----------------------------------------------------------

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        due = time.monotonic()
        index = 0
        try:
            while not self._stop.is_set() and not self._unplug.is_set():
                if not self._running.is_set():
                    self._running.wait()
                    due = time.monotonic()
                    continue
                delay = due - time.monotonic()
                if delay > 0 and self._stop.wait(delay):
                    break
                due += period
                with self._lock:
                    garbage, self._garbage = self._garbage, []
                line = self.line_format.format(self.value(index / self.rate_hz))
                index += 1
                self._write(b"".join(garbage) + line.encode("ascii"), len(garbage))
        finally:
            if self._unplug.is_set():
                self._close_fds()
                self._unplugged.set()

    def _write(self, chunk: bytes, garbage: int) -> None:
        if len(self._pending) + len(chunk) > MAX_PENDING_BYTES:
            self.lines_dropped += 1 + garbage
            return
        self._pending += chunk
        self.lines_sent += 1
        self.garbage_sent += garbage
        master = self._master
        if master is None:  # closed by an unplug between two lines
            return
        try:
            written = os.write(master, self._pending)
        except BlockingIOError:
            return
        del self._pending[:written]

    def _close_fds(self) -> None:
        for fd in (self._master, self._slave):
            if fd is not None:
                os.close(fd)
        self._master = self._slave = None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rate", type=float, default=100.0, help="lines per second")
    parser.add_argument("--offset", type=float, default=0.0, help="reading at rest")
    parser.add_argument("--amplitude", type=float, default=1.0, help="sine amplitude")
    parser.add_argument("--period", type=float, default=5.0, help="sine period, s")
    parser.add_argument("--format", default="{:+09.3f}\r\n", help="str.format of one line")
    parser.add_argument(
        "--garbage-every", type=int, default=0, help="a garbage line every N readings"
    )
    args = parser.parse_args(argv)

    def value(t: float) -> float:
        return args.offset + args.amplitude * math.sin(2 * math.pi * t / args.period)

    with SimSerialAmplifier(args.rate, value, args.format.encode().decode("unicode_escape")) as sim:
        print(sim.port, flush=True)
        try:
            while True:
                time.sleep(1.0 if not args.garbage_every else args.garbage_every / args.rate)
                if args.garbage_every:
                    sim.send_garbage(b"#garbage#")
        except KeyboardInterrupt:
            pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
