"""The controller's fast report socket (30003 at 100 Hz or 30000 at 250 Hz), read by the XArm.

We read it ourselves instead of through the SDK: the SDK's own report thread keeps the
5 Hz "rich" socket it needs for error codes, its callbacks run on its thread (where we
must not block), and its `report_type` switch would take the error codes away. Each
frame is `u32 BE length | payload`; the offsets below match xarm/x3/report.py of
xarm-python-sdk 1.18.4 (`tests/test_xarm.py` checks them against its ctypes layout).
"""

import contextlib
import math
import socket
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from rig.xarm.errors import link_lost

RATES_HZ = {30003: 100.0, 30000: 250.0}

# port: (offset of state|mode byte, cmdnum u16 BE, actual TCP pose 6 x f32 LE, timestamp u64 BE)
_LAYOUT = {30003: (4, 5, 35, None), 30000: (12, 13, 472, 4)}
_MIN_SIZE = {30003: 59, 30000: 496}
_MAX_SIZE = 4096
_POLL_S = 0.1
_SILENCE_S = 1.0  # 100 or 250 frames missed: the link is gone, not merely late


@dataclass(frozen=True, slots=True)
class ReportFrame:
    """One report: controller state and the measured TCP pose (mm, degrees)."""

    seq: int
    received_ns: int  # session clock
    received_s: float  # time.monotonic(), for timeouts
    state: int
    mode: int
    cmdnum: int
    pose: tuple[float, float, float, float, float, float]
    controller_us: int | None = None


def parse_frame(port: int, data: bytes) -> tuple[int, int, int, tuple, int | None]:
    """(state, mode, cmdnum, pose mm|deg, controller µs or None) from a whole frame."""
    state_at, cmd_at, pose_at, time_at = _LAYOUT[port]
    state_mode = data[state_at]
    (cmdnum,) = struct.unpack_from(">H", data, cmd_at)
    x, y, z, roll, pitch, yaw = struct.unpack_from("<6f", data, pose_at)
    stamp = struct.unpack_from(">Q", data, time_at)[0] if time_at is not None else None
    pose = (x, y, z, math.degrees(roll), math.degrees(pitch), math.degrees(yaw))
    return state_mode & 0x0F, state_mode >> 4, cmdnum, pose, stamp


class ReportSocket:
    """One report socket, read frame by frame on the XArm's reader thread.

    `read_frame` raises a link fault (EOF, a second of silence, a frame of a wrong size)
    and returns None when the reader was told to stop (or a frame had no finite pose).
    """

    def __init__(self, ip: str, port: int, now_ns: Callable[[], int]) -> None:
        if port not in _LAYOUT:
            raise ValueError(f"report port must be one of {sorted(_LAYOUT)}, not {port}")
        self.ip, self.port = ip, port
        self._now_ns = now_ns
        self._sock: socket.socket | None = None
        self._seq = 0

    def open(self) -> "ReportSocket":
        try:
            # an explicit timeout: the SDK sets a process-wide default of 1 s
            sock = socket.create_connection((self.ip, self.port), timeout=3.0)
        except OSError as e:
            raise link_lost(f"cannot open report port {self.ip}:{self.port}: {e}") from e
        sock.settimeout(_POLL_S)
        self._sock = sock
        return self

    def interrupt(self) -> None:
        """Wake a read in progress (it then sees its stop); from any thread."""
        if self._sock is not None:
            with contextlib.suppress(OSError):  # already gone: the peer closed first
                self._sock.shutdown(socket.SHUT_RDWR)

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()

    def read_frame(self, stop: threading.Event) -> ReportFrame | None:
        data = self._read(4, stop)
        if data is None:
            return None
        size = struct.unpack(">I", data)[0]
        if not _MIN_SIZE[self.port] <= size <= _MAX_SIZE:
            raise link_lost(f"report frame of {size} bytes on port {self.port}")
        data = self._read(size - 4, stop)
        if data is None:
            return None
        received_ns, received_s = self._now_ns(), time.monotonic()
        self._seq += 1
        state, mode, cmdnum, pose, stamp = parse_frame(self.port, b"\0\0\0\0" + data)
        if not all(math.isfinite(v) for v in pose):
            return None  # the SDK filters these too: keep the last good pose
        return ReportFrame(self._seq, received_ns, received_s, state, mode, cmdnum, pose, stamp)

    def _read(self, n: int, stop: threading.Event) -> bytes | None:
        if self._sock is None:
            raise link_lost(f"report port {self.port} is not open")
        chunks, got, silent_since = [], 0, time.monotonic()
        while got < n:
            if stop.is_set():
                return None
            try:
                chunk = self._sock.recv(n - got)
            except TimeoutError:
                if time.monotonic() - silent_since > _SILENCE_S:
                    raise link_lost(f"no report on port {self.port} for {_SILENCE_S:g} s") from None
                continue
            except OSError as e:
                if stop.is_set():
                    return None  # shut down by interrupt()
                raise link_lost(f"report port {self.port}: {e}") from e
            if not chunk:
                if stop.is_set():
                    return None
                raise link_lost("the controller closed the report socket")
            chunks.append(chunk)
            got += len(chunk)
            silent_since = time.monotonic()
        return b"".join(chunks)
