"""`FakeXArm`: the fake controller on loopback sockets, with threads, hooks and faults."""

import contextlib
import errno
import ipaddress
import math
import selectors
import socket
import threading
import time
from collections.abc import Callable

from rig.errors import ConfigError
from rig.sim.wire.fake_xarm import wire
from rig.sim.wire.fake_xarm.controller import FakeController

DEFAULT_VERSION = "6,6,XS1304K21B42,AC1303A21B43,v2.6.108"  # axis, type, arm SN, box SN
# A real controller listens on 502, which only root may bind. The fake takes 5020, the
# port Modbus-TCP tools use without root; the XArm driver is told through the rig file's
# arm.control_port (the wire-level simulated rig does that itself).
CONTROL_PORT = 5020
REPORT_PORTS = (30000, 30002, 30003)
HOME = (350.0, 0.0, 250.0, 180.0, 0.0, 0.0)
_POLL_S = 0.1


class FakeXArm:
    """A loopback xArm controller that the unmodified xarm-python-sdk connects to.

    It listens on `host` (a 127.x.y.z address: the SDK's report ports are literal, so each
    fake needs an address of its own) on the control port and the report ports 30000
    (250 Hz), 30002 (5 Hz, what the SDK reads) and 30003 (100 Hz). The control port is
    5020 unless told otherwise, so no root is needed; an `XArm` reaches it with
    `control_port=5020` (the rig file's `arm.control_port`), a bare SDK client with
    `rig.xarm.sdk.open_sdk(host, 5020)`. 502, a real controller's, needs root.

    The TCP moves along each commanded line on a trapezoidal profile at the commanded
    speed and acceleration. `on_pose(pose)` (mm, degrees) is called from the fake's motion
    thread every millisecond while the TCP moves and once when it comes to rest, so a
    coupling to simulated physics can follow it; `pose` reads it any time. Another process
    reads it as any controller client would: from report port 30000 (250 Hz) or 30003.
    """

    def __init__(
        self,
        host: str = "127.0.0.2",
        control_port: int = CONTROL_PORT,
        *,
        version: str = DEFAULT_VERSION,
        home: tuple = HOME,
        on_pose: Callable[[tuple], None] | None = None,
    ) -> None:
        try:
            loopback = ipaddress.ip_address(host).is_loopback
        except ValueError:
            loopback = False
        if not loopback:
            raise ConfigError(f"the fake xArm binds only to loopback; use 127.0.0.N, not {host!r}")
        self.host, self.control_port = host, control_port
        _axis, _type, robot_sn, box_sn, _ = version.split(",", 4)
        self.controller = FakeController(version, robot_sn, box_sn, home)
        self.on_pose = on_pose
        self.hook_error: BaseException | None = None
        self._running = threading.Event()
        self._listeners: dict[socket.socket, int] = {}
        self._connections: list[socket.socket] = []
        self._conn_lock = threading.Lock()
        self._threads: list[threading.Thread] = []

    # --- lifecycle ---------------------------------------------------------------------

    def start(self) -> "FakeXArm":
        for port in (self.control_port, *REPORT_PORTS):
            try:
                listener = socket.create_server((self.host, port))
            except PermissionError as e:
                self._close_listeners()
                raise ConfigError(
                    f"cannot listen on {self.host}:{port} ({e.strerror}): ports below 1024 "
                    f"need root; leave the control port at its default, {CONTROL_PORT}, and "
                    "give the same arm.control_port in the rig file"
                ) from e
            except OSError as e:
                self._close_listeners()
                if e.errno != errno.EADDRINUSE:
                    raise
                raise ConfigError(
                    f"cannot listen on {self.host}:{port}: it is in use, by another fake xArm "
                    "(another wire-level run on this machine) or another program; give this "
                    "one a 127.0.0.N address of its own"
                ) from e
            listener.settimeout(_POLL_S)  # the SDK changes the process's default timeout
            self._listeners[listener] = port
        self._running.set()
        self._spawn(self._accept_loop, "accept")
        self._spawn(self._motion_loop, "motion")
        return self

    def guide(self, pose) -> None:
        """Move the arm by hand to `pose` (mm, degrees), as an operator in manual mode."""
        self.controller.guide(tuple(pose))

    def stop(self) -> None:
        """Close every socket and join every thread; re-raise what the `on_pose` hook raised."""
        self._running.clear()
        self.drop_link()
        for thread in self._threads:
            thread.join(timeout=5.0)
        self._threads.clear()
        self._close_listeners()
        if self.hook_error is not None:
            error, self.hook_error = self.hook_error, None
            raise error

    def __enter__(self) -> "FakeXArm":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def listening(self) -> str:
        """Where it listens, in words."""
        rates = ", ".join(f"{p} ({wire.REPORTS[p][0]:g} Hz)" for p in REPORT_PORTS)
        return f"fake xArm controller on {self.host}: control {self.control_port}, reports {rates}"

    # --- fault injection ---------------------------------------------------------------

    def inject_collision(
        self, after_mm: float | None = None, after_s: float | None = None, code: int = 31
    ) -> None:
        """Trip `code` (C31) once the current or next line has gone `after_mm` or run `after_s`."""
        if after_mm is None and after_s is None:
            raise ValueError("give after_mm or after_s")
        with self.controller.lock:
            self.controller.collision = (after_mm, after_s, code)

    def inject_error(self, code: int) -> None:
        """Latch controller error `code` now: the arm stops (state 4)."""
        with self.controller.lock:
            self.controller.halt(time.monotonic(), error=code)

    def drop_link(self) -> None:
        """Close every client connection (the SDK's calls then return -1); keep listening."""
        with self._conn_lock:
            connections, self._connections = self._connections, []
        for conn in connections:
            with contextlib.suppress(OSError):
                conn.shutdown(socket.SHUT_RDWR)
            conn.close()

    # --- what tests and couplings read -------------------------------------------------

    @property
    def pose(self) -> tuple:
        """TCP pose now: x, y, z (mm), roll, pitch, yaw (degrees)."""
        with self.controller.lock:
            self.controller.advance(time.monotonic())
            pose = self.controller.pose_now()
        return _degrees(pose)

    @property
    def position(self) -> tuple[float, float, float]:
        return self.pose[:3]

    def position_at(self, t_s: float) -> tuple[float, float, float]:
        """The TCP position (mm) at `t_s` on the monotonic clock, a moment not after now:
        where the arm was when a sensor sampled it, rather than when the sample came to be
        handled (a few ms later, by however long the host took, which read as a jittery
        speed). A line that ended between then and now is read at its end."""
        with self.controller.lock:
            self.controller.advance(time.monotonic())
            line = self.controller.line
            if line is None:
                return self.controller.rest[:3]
            return line.pose(t_s)[:3]  # a line that starts after t_s: its start

    def _read(self, name: str):
        with self.controller.lock:
            self.controller.advance(time.monotonic())
            return getattr(self.controller, name)

    state = property(
        lambda self: self._read("state"), doc="1 moving, 2 ready, 4 stopped, 5 mode changed"
    )
    mode = property(lambda self: self._read("mode"))
    error_code = property(lambda self: self._read("error"))
    cmdnum = property(lambda self: self._read("cmdnum"))
    enabled = property(lambda self: self._read("enabled"))
    halted_at = property(
        lambda self: self._read("halted_at"),
        doc="time.monotonic() when the TCP comes to rest after the latest stop (known at once)",
    )
    collision_sensitivity = property(lambda self: self._read("collision_sensitivity"))
    tcp_load = property(lambda self: self._read("tcp_load"))
    cgpio_outputs = property(lambda self: list(self._read("cgpio")))
    tgpio_outputs = property(lambda self: list(self._read("tgpio")))
    analog_outputs = property(lambda self: list(self._read("analog")), doc="AO0, AO1 in volts")

    @property
    def outputs(self) -> tuple[list[int], list[float]]:
        """The digital (CO/DO) and analogue (AO) outputs, read together under one lock."""
        with self.controller.lock:
            self.controller.advance(time.monotonic())
            return list(self.controller.cgpio), list(self.controller.analog)
    gpio_writes = property(lambda self: list(self._read("gpio_writes")))
    registers = property(lambda self: list(self._read("registers")), doc="every register requested")
    moves = property(lambda self: list(self._read("moves")))
    ignored_moves = property(lambda self: list(self._read("ignored_moves")))
    reset_outputs_when_stopped = property(
        lambda self: dict(self._read("reset_outputs_when_stopped"))
    )

    @property
    def speed(self) -> float:
        with self.controller.lock:
            line = self.controller.line
            return line.at(time.monotonic())[1] if line is not None else 0.0

    # --- threads -----------------------------------------------------------------------

    def _spawn(self, target, name: str, *args) -> None:
        thread = threading.Thread(target=target, args=args, name=f"fake-xarm-{name}", daemon=True)
        self._threads.append(thread)
        thread.start()

    def _accept_loop(self) -> None:
        with selectors.DefaultSelector() as selector:
            for listener in self._listeners:
                selector.register(listener, selectors.EVENT_READ)
            while self._running.is_set():
                for key, _ in selector.select(timeout=_POLL_S):
                    ready = key.fileobj
                    if not isinstance(ready, socket.socket):  # we registered only sockets
                        continue
                    try:
                        conn, _addr = ready.accept()
                    except OSError:
                        continue  # closed by stop() while we looked
                    port = self._listeners.get(ready)
                    with self._conn_lock:
                        self._connections.append(conn)
                    if port == self.control_port:
                        self._spawn(self._serve_control, f"control-{port}", conn)
                    else:
                        self._spawn(self._serve_report, f"report-{port}", conn, port)

    def _serve_control(self, conn: socket.socket) -> None:
        conn.settimeout(_POLL_S)
        lock = threading.Lock()

        def send(data: bytes) -> None:
            with lock, contextlib.suppress(OSError):  # a dropped link: the client sees -1
                conn.sendall(data)

        buffer = b""
        while self._running.is_set():
            try:
                chunk = conn.recv(4096)
            except TimeoutError:
                continue
            except OSError:
                return
            if not chunk:
                return
            frames, buffer = wire.split_frames(buffer + chunk)
            for frame in frames:
                trans_id, prot_id, register, payload = wire.parse_request(frame)
                if prot_id not in (2, 3):
                    continue  # heartbeat (prot 1) or standard Modbus: not served
                answer, outbox = self.controller.request(register, payload, trans_id, prot_id, send)
                send(answer)
                for deliver, data in outbox:
                    deliver(data)

    def _serve_report(self, conn: socket.socket, port: int) -> None:
        rate, build = wire.REPORTS[port]
        conn.settimeout(1.0)  # a client that stops reading is dropped, not waited for
        period, due = 1.0 / rate, time.monotonic()
        while self._running.is_set():
            try:
                conn.sendall(build(self.controller.snapshot()))
            except OSError:
                return
            # A fixed schedule, as a real-time controller keeps: when this thread was held
            # up (it shares the GIL and the CPUs with the SDK under test), the frames that
            # fell due meanwhile go out at once, as a controller's frames would have been
            # waiting in the client's socket buffer. Only a second's stall starts afresh.
            due += period
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -1.0:
                due = time.monotonic()

    def _motion_loop(self) -> None:
        last = None
        while self._running.is_set():
            with self.controller.lock:
                self.controller.advance(time.monotonic())
                outbox = self.controller.take_outbox()
                pose = self.controller.pose_now()
            for deliver, data in outbox:
                deliver(data)
            if self.on_pose is not None and pose != last and self.hook_error is None:
                try:
                    self.on_pose(_degrees(pose))
                except Exception as e:  # noqa: BLE001 - stored, re-raised by stop()
                    self.hook_error = e
            last = pose
            time.sleep(0.001)

    def _close_listeners(self) -> None:
        for listener in self._listeners:
            listener.close()
        self._listeners = {}


def _degrees(pose: tuple) -> tuple:
    return tuple(pose[:3]) + tuple(math.degrees(a) for a in pose[3:])
