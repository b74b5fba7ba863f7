"""The sensor board on a pty: the firmware's real frames at 150 Hz, for the real driver.

One thread owns the pty's master. It plays the Mega and its USB bridge: a `micros()`
that drifts by `drift_ppm`, frames leaving the UART `latency_ns` after their capture and
reaching the host in 4.096 ms bursts, STATUS once a second, the host's commands obeyed
(outputs, with the firmware's 500 ms safe-state fallback; HELLO requests). As on the
real board, opening the port resets it (HELLO, `seq` and `micros()` from zero).

Faults on demand: damaged bytes and dropped frames at seeded rates, a stall, an unplug
(the master closes: the driver sees the real exception), a replug (a new pty behind the
same `link`), a board reset.

    python -m rig.sim.wire.pty_board --drift-ppm 3000 --corrupt 0.02 --drop 0.01 \
        --link /tmp/rig-board

prints the port to give as `[board] port` and runs until Ctrl-C.
"""

import argparse
import contextlib
import errno
import os
import queue
import signal
import threading
import time
import tty
from dataclasses import dataclass

import numpy as np

from rig.board import protocol as wire
from rig.errors import ConfigError, RigError
from rig.sim.wire.board_source import RawCounts, Source, WorldSource
from rig.sim.wire.usb_link import USB_FLUSH_NS, device_micros, next_flush_ns

POLL_NS = 2_000_000
SIM_BUILD_HASH = 0x51D0B0A2  # what the simulated firmware reports as its build
REQUEST_TIMEOUT_S = 2.0


@dataclass(frozen=True, slots=True)
class SentFrame:
    """One sample as the board produced it, and what became of it on the wire."""

    frame: wire.SampleFrame
    capture_ns: int  # time.monotonic_ns() at the start of its read cycle
    send_ns: int  # when it left the board's UART
    dropped: bool
    corrupted: bool
    wire: bytes  # the bytes as written, damage included (empty when dropped)


class PtyBoard:
    """A simulated sensor board writing real frames into a pty; `port` is for the driver."""

    def __init__(
        self,
        source: Source | None = None,
        *,
        rate_hz: float = 150.0,
        drift_ppm: float = 0.0,
        usb_flush_ns: int = USB_FLUSH_NS,
        corrupt: float = 0.0,
        drop: float = 0.0,
        seed: int = 0,
        link: str | None = None,
        boot_delay_s: float = 0.05,
        latency_ns: int = wire.CAPTURE_TO_WIRE_NS,
        keep_log: bool = False,
        loadcell: bool | None = None,
    ) -> None:
        self.source = source if source is not None else WorldSource(seed, rate_hz)
        # whether samples carry a load-cell count; a WorldSource knows
        self.loadcell = getattr(self.source, "loadcell", False) if loadcell is None else loadcell
        self.rate_hz = rate_hz
        self.drift_ppm = drift_ppm
        self.usb_flush_ns = usb_flush_ns
        self.corrupt, self.drop = corrupt, drop
        self.link = link
        self.boot_delay_ns = round(boot_delay_s * 1e9)
        self.latency_ns = latency_ns
        self.log: list[SentFrame] | None = [] if keep_log else None
        self.frames_sent = self.frames_dropped = self.frames_corrupted = 0
        self.bytes_written = self.overflow_bytes = 0
        self.boots = self.host_timeouts = self.bad_commands = 0
        self.outputs = wire.DEFAULT_SAFE_OUTPUTS
        self.stall_began_ns: int | None = None
        self.tty = ""
        self._rng = np.random.default_rng([seed, 9])  # sample frames: one draw set each
        self._other_rng = np.random.default_rng([seed, 10])  # HELLO and STATUS
        self._master: int | None = None
        self._requests: queue.SimpleQueue = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._deframer = wire.Deframer()
        self._origin_ns: int | None = None
        self._host_open = False
        self._sketch_ns: int | None = None  # when the sketch started (micros() = 0)
        self._host_alive = self._host_silent = False
        self._last_command_ns = 0
        # (leaves the UART at, bytes as sent, bytes before the damage)
        self._pending: list[tuple[int, bytes, bytes]] = []
        # with keep_log: every write as (bytes before damage, bytes as written), in order
        self.wire_log: list[tuple[bytes, bytes]] | None = [] if keep_log else None
        self._phase_ns = int(self._other_rng.integers(0, max(1, usb_flush_ns)))
        self._period_ns = 1e9 / rate_hz / (1 + drift_ppm * 1e-6)

    @property
    def port(self) -> str:
        """The path the driver opens: the link where there is one, else the pty itself."""
        return self.link or self.tty

    # --- lifecycle ---------------------------------------------------------------------

    def start(self) -> "PtyBoard":
        """Make the pty and start the board; it boots when the driver opens the port."""
        if self._thread is None:
            self._plug()
            self._thread = threading.Thread(target=self._run, name="pty-board", daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        """Stop the board and close the pty."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(REQUEST_TIMEOUT_S)
            self._thread = None
        self._unplug()
        if self.link and os.path.islink(self.link):
            os.unlink(self.link)

    def __enter__(self) -> "PtyBoard":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    # --- faults, applied by the board's thread before these return ---------------------

    def stall(self, ms: float) -> None:
        """Send nothing for `ms` (the board hangs; the next frame is flagged skipped)."""
        self._request(lambda now: self._begin_stall(now, ms))

    def unplug(self) -> None:
        """Close the master, as a pulled cable: the driver's next read fails."""
        self._request(lambda now: self._unplug())

    def replug(self) -> None:
        """A new pty behind the same `link`, the board powered up and waiting for a host."""
        self._request(lambda now: self._plug())

    def reset(self) -> None:
        """Restart the board: HELLO again, `seq` and `micros()` from zero."""
        self._request(self._boot)

    def _request(self, action) -> None:
        done = threading.Event()
        self._requests.put((action, done))
        if not done.wait(REQUEST_TIMEOUT_S):
            raise RuntimeError("the simulated board's thread did not answer; is it started?")

    # --- the board's thread ------------------------------------------------------------

    def _run(self) -> None:
        next_flush = 0
        while not self._stop.is_set():
            now = time.monotonic_ns()
            while not self._requests.empty():
                action, done = self._requests.get()
                action(now)
                done.set()
            self._poll_host(now)
            if self._sketch_ns is not None and self._master is not None:
                if self.usb_flush_ns:
                    if next_flush + self.usb_flush_ns <= now:  # fell behind: catch up
                        next_flush = next_flush_ns(now, self._phase_ns, self.usb_flush_ns)
                    self._produce(until_ns=next_flush)
                    if now >= next_flush:
                        self._flush(next_flush)
                        next_flush += self.usb_flush_ns
                else:
                    self._produce(until_ns=now)
                    self._flush(now)
            wake = now + POLL_NS
            if self._sketch_ns is not None and self.usb_flush_ns:
                wake = min(wake, next_flush)
            delay = (wake - time.monotonic_ns()) / 1e9
            if delay > 0:
                self._stop.wait(delay)

    @property
    def booted(self) -> bool:
        """Whether its first sketch has started, so `monotonic_ns` knows the origin."""
        return self._origin_ns is not None

    def monotonic_ns(self, t_ns: int) -> int:
        """A time its source was handed (from the board's origin) on the host's monotonic clock."""
        return t_ns + self._origin()

    def _origin(self) -> int:
        """When the first sketch started: the origin of the times handed to the source."""
        if self._origin_ns is None:
            raise RigError("the simulated board has not booted yet: connect to it first")
        return self._origin_ns

    def _sketch_start(self) -> int:
        """When the running sketch started (micros() = 0); asked only while one runs."""
        if self._sketch_ns is None:
            raise RigError("the simulated board's sketch is not running")
        return self._sketch_ns

    def _plug(self, now: int | None = None) -> None:
        self._unplug()
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no newline translation: bytes as the UART sends them
        self.tty = os.ttyname(slave)
        os.close(slave)  # so the master reads EIO until a host opens the port
        os.set_blocking(master, False)
        self._master = master
        self._host_open = False
        if self.link:
            tmp = f"{self.link}.{os.getpid()}.tmp"
            if os.path.lexists(tmp):
                os.unlink(tmp)
            os.symlink(self.tty, tmp)
            os.replace(tmp, self.link)

    def _unplug(self) -> None:
        if self._master is not None:
            os.close(self._master)
        self._master = None
        self._sketch_ns = None
        self._host_open = False

    def _poll_host(self, now: int) -> None:
        if self._master is None:
            return
        try:
            data = os.read(self._master, 4096)
            is_open = True
        except BlockingIOError:
            data, is_open = b"", True
        except OSError as e:
            if e.errno != errno.EIO:
                raise
            data, is_open = b"", False  # nobody has the port open
        if is_open and not self._host_open:
            self._boot(now)  # opening the port pulls DTR: the Mega resets
        elif self._host_open and not is_open:
            self._sketch_ns = None  # with no host, frames go nowhere until the next reset
        self._host_open = is_open
        for chunk in self._deframer.feed(data):
            self._command(chunk, now)
        if self._host_alive and now - self._last_command_ns > wire.HOST_TIMEOUT_NS:
            self._host_alive, self._host_silent = False, True
            self.outputs = wire.DEFAULT_SAFE_OUTPUTS
            self.host_timeouts += 1

    def _command(self, chunk: bytes, now: int) -> None:
        try:
            kind, arg = wire.parse_command(wire.decode(chunk))
        except wire.FrameError:
            self.bad_commands += 1
            return
        if kind == wire.SET_OUTPUTS:
            self.outputs = arg & (wire.OUTPUT_VALVE | wire.OUTPUT_MAGNET)
            self._host_alive, self._host_silent = True, False
            self._last_command_ns = now
        else:
            self._queue_other(wire.pack_hello(self._hello(now)), now)

    def _boot(self, now: int) -> None:
        self.boots += 1
        self._sketch_ns = now + self.boot_delay_ns
        if self._origin_ns is None:
            self._origin_ns = self._sketch_ns
        self._seq = 0
        self._tick = 1  # the first timer tick comes one period after setup()
        self._skipped = False
        self._stall_until = 0
        self._pending = []
        self._host_alive = self._host_silent = False
        self._last_command_ns = now
        self.outputs = wire.DEFAULT_SAFE_OUTPUTS
        self._queue_other(wire.pack_hello(self._hello(self._sketch_ns)), self._sketch_ns)

    def _begin_stall(self, now: int, ms: float) -> None:
        self.stall_began_ns = now
        self._stall_until = now + round(ms * 1e6)

    def _micros(self, t_ns: int) -> int:
        return device_micros(max(0, t_ns - self._sketch_start()), self.drift_ppm)

    def _hello(self, t_ns: int) -> wire.Hello:
        features = wire.FEATURE_OUTPUTS | (wire.FEATURE_NAU7802 if self.loadcell else 0)
        return wire.Hello(
            self._seq, self._micros(t_ns), wire.PROTOCOL_VERSION, (1, 0, 0), SIM_BUILD_HASH,
            self.rate_hz, features, 0b111, wire.DEFAULT_SAFE_OUTPUTS,
        )  # fmt: skip

    def _produce(self, until_ns: int) -> None:
        """Make every frame that leaves the UART by `until_ns`."""
        sketch, origin = self._sketch_start(), self._origin()
        while True:
            capture = sketch + round(self._tick * self._period_ns)
            send = capture + self.latency_ns
            if send > until_ns:
                return
            self._tick += 1
            counts = self.source(capture - origin)
            if capture < self._stall_until:
                self._skipped = True  # the board hangs: this tick never becomes a frame
                continue
            self._sample(counts, capture, send)

    def _sample(self, counts: RawCounts, capture: int, send: int) -> None:
        imu, adc, loadcell = counts
        flags = (wire.FLAG_FRAME_SKIPPED if self._skipped else 0) | (
            wire.FLAG_HOST_SILENT if self._host_silent else 0
        )
        self._skipped = False
        frame = wire.SampleFrame(flags, self._seq, self._micros(capture), imu, adc, loadcell)
        self._seq = (self._seq + 1) & 0xFFFF
        data = wire.encode(wire.pack_sample(frame))
        dropped = bool(self._rng.random() < self.drop)
        damaged = self._damage(data, self._rng)
        corrupted = damaged != data
        if dropped:
            self.frames_dropped += 1
            damaged = b""
        else:
            self.frames_sent += 1
            self.frames_corrupted += corrupted
            self._pending.append((send, damaged, data))
        if self.log is not None:
            self.log.append(SentFrame(frame, capture, send, dropped, corrupted, damaged))
        if self._seq % round(self.rate_hz) == 0:
            status = wire.Status(
                self._seq, frame.t_us, (0, 0, 0), 0, 0,
                self.bad_commands, self.host_timeouts, self.outputs, 0b111,
            )  # fmt: skip
            self._queue_other(wire.pack_status(status), send)

    def _queue_other(self, payload: bytes, send: int) -> None:
        data = wire.encode(payload)
        self._pending.append((send, self._damage(data, self._other_rng), data))

    def _damage(self, data: bytes, rng: np.random.Generator) -> bytes:
        hit = rng.random(len(data)) < self.corrupt
        flips = rng.integers(1, 256, len(data))
        if not hit.any():
            return data
        raw = np.frombuffer(data, dtype=np.uint8) ^ np.where(hit, flips, 0).astype(np.uint8)
        return raw.tobytes()

    def _flush(self, at_ns: int) -> None:
        """What the USB bridge has by `at_ns` goes to the host in one write."""
        if not self._pending or self._master is None:
            return
        ready = [p for p in self._pending if p[0] <= at_ns]
        if not ready:
            return
        data = b"".join(p[1] for p in ready)
        if self.wire_log is not None:
            self.wire_log.extend((p[2], p[1]) for p in ready)
        try:
            written = os.write(self._master, data)
        except BlockingIOError:
            written = 0  # nobody reads: like the bridge, drop what does not fit
        except OSError as e:
            if e.errno != errno.EIO:
                raise
            written = 0
        self.bytes_written += written
        self.overflow_bytes += len(data) - written
        # counted before they leave the queue, so `idle` never shows bytes uncounted
        self._pending = [p for p in self._pending if p[0] > at_ns]

    @property
    def idle(self) -> bool:
        """Nothing produced is waiting for the USB bridge."""
        return not self._pending


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--drift-ppm", type=float, default=3000.0, help="micros() drift")
    parser.add_argument("--corrupt", type=float, default=0.0, help="fraction of bytes damaged")
    parser.add_argument("--drop", type=float, default=0.0, help="fraction of frames dropped")
    parser.add_argument("--link", help="a symlink to the pty, stable across replugs")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rate", type=float, default=150.0, help="frames per second")
    parser.add_argument("--loadcell", action="store_true", help="append a bridge ADC count")
    args = parser.parse_args(argv)
    _check_arguments(args)
    source = WorldSource(args.seed, args.rate, loadcell=args.loadcell)
    board = PtyBoard(
        source, rate_hz=args.rate, drift_ppm=args.drift_ppm, corrupt=args.corrupt,
        drop=args.drop, seed=args.seed, link=args.link,
    )  # fmt: skip
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with board:
        print(board.port, flush=True)
        with contextlib.suppress(KeyboardInterrupt):
            stop.wait()
    return 0


def _check_arguments(args) -> None:
    """Refuse values the simulator cannot run with, as one line each."""
    if not 0 <= args.seed < 2**32:
        raise ConfigError(f"--seed is a whole number from 0 to 2**32 - 1, not {args.seed}")
    if not 0 < args.rate <= 10_000:
        raise ConfigError(
            f"--rate is frames per second, above 0 and at most 10000, not {args.rate:g}"
        )
    for name in ("corrupt", "drop"):
        value = getattr(args, name)
        if not 0 <= value <= 1:
            raise ConfigError(f"--{name} is a fraction from 0 to 1, not {value:g}")
    if not abs(args.drift_ppm) < 1e6:
        raise ConfigError(f"--drift-ppm is a clock drift below 1e6 ppm, not {args.drift_ppm:g}")


if __name__ == "__main__":
    raise SystemExit(main())
