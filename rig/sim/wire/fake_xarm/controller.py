"""The fake controller's state machine: registers in, state and motion out. No sockets.

Every method that touches state runs under `lock`; `advance(now)` brings the motion up to
`now` first, so a reply or a report always describes the present. Feedback frames that
become due are returned as `(send, bytes)` pairs for the caller to write after the lock
is released.
"""

import math
import struct
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

from rig.sim.wire.fake_xarm import wire
from rig.sim.wire.fake_xarm.motion import Line

Send = Callable[[bytes], None]
Outbox = list[tuple[Send, bytes]]

STOP_DECEL_MM_S2 = 2000.0  # assumed: a real xArm's stop ramp is not documented
IGNORE_MOVES_WITHIN_S = 0.1  # SDK issue #59: moves sent sooner after set_state(0) are lost
# tool-flange output bits of register 0x0A15, pins 0..4 (xarm/core/wrapper/uxbus_cmd.py)
_TGPIO_BITS = (
    (0x0100, 0x0001),
    (0x0200, 0x0002),
    (0x1000, 0x0010),
    (0x0400, 0x0004),
    (0x0800, 0x0008),
)


@dataclass
class Move:
    """A queued line: target (mm, rad), speed, acceleration, who waits for its feedback."""

    target: tuple
    speed: float
    accel: float
    feedback: list = field(default_factory=list)  # (send, trans_id, prot_id, register)


@dataclass(frozen=True, slots=True)
class GpioWrite:
    """One output write as the controller received it."""

    kind: str  # "controller" or "tool"
    pin: int
    value: int
    sync: bool | None  # None: the SDK sent no sync byte (firmware < 2.4.101)


class FakeController:
    """Registers, state, a queue of lines, GPIO and injected faults."""

    def __init__(
        self, version: str, robot_sn: str, box_sn: str, home: tuple, clock=time.monotonic
    ) -> None:
        self.lock = threading.Lock()
        self.clock = clock
        self.version, self.robot_sn, self.box_sn = version, robot_sn, box_sn
        self.state, self.mode, self.error, self.warning = 4, 0, 0, 0
        self.enabled = False
        self.rest = tuple(home[:3]) + tuple(math.radians(a) for a in home[3:])
        self.queue: deque[Move] = deque()
        self.current: Move | None = None
        self.line: Line | None = None
        self.feedback_mask = 0
        self.collision_sensitivity, self.teach_sensitivity = 3, 3
        self.tcp_load = (0.0, 0.0, 0.0, 0.0)
        self.reset_outputs_when_stopped = {0: True, 1: True}  # on, so a backend must decide
        self.cgpio = [0] * 16
        self.tgpio = [0] * 5
        self.analog = [0.0, 0.0]  # AO0, AO1 in volts (set_cgpio_analog)
        self.gpio_writes: list[GpioWrite] = []
        self.registers: list[int] = []
        self.moves: list[Move] = []
        self.ignored_moves: list[Move] = []
        self.ready_since = -math.inf
        self.halted_at: float | None = None
        self.collision: tuple[float | None, float | None, int] | None = None
        self._outbox: Outbox = []
        self._caller: tuple = (None, 0, 0, 0)
        self._handlers = {
            1: self._get_version, 2: self._get_sn, 11: self._motion_enable, 12: self._set_state,
            13: lambda p: bytes([self.state]), 14: lambda p: struct.pack(">H", self.cmdnum),
            15: lambda p: bytes([self.error, self.warning]), 16: self._clean_error,
            17: self._clean_warning, 19: self._set_mode, 21: self._move_line, 30: self._servo,
            36: self._set_load, 37: self._set_collision, 38: self._set_teach,
            41: lambda p: wire.floats(self.pose_now()), 42: self._joints,
            127: self._tgpio_write, 128: self._tgpio_read, 131: lambda p: struct.pack(">H", 0),
            134: self._cgpio_write, 135: lambda p: self._analog_write(0, p),
            136: lambda p: self._analog_write(1, p), 146: self._io_reset, 253: self._feedback_check,
            254: self._feedback_type,
        }  # fmt: skip

    # --- what the server calls ---------------------------------------------------------

    def request(
        self, register: int, payload: bytes, trans_id: int, prot_id: int, send: Send
    ) -> tuple[bytes, Outbox]:
        """Handle one control request; return the reply frame and due feedback frames."""
        with self.lock:
            self.advance(self.clock())
            self.registers.append(register)
            status = self._status()  # as things stood when the request arrived
            self._caller = (send, trans_id, prot_id, register)
            data = self._handlers.get(register, lambda p: b"")(payload)
            return wire.reply(trans_id, prot_id, register, status, data), self.take_outbox()

    def take_outbox(self) -> Outbox:
        """Feedback frames that became due, to send once the lock is released."""
        outbox, self._outbox = self._outbox, []
        return outbox

    def snapshot(self) -> wire.Snapshot:
        with self.lock:
            now = self.clock()
            self.advance(now)
            velocity = self.line.velocity(now) if self.line else (0.0, 0.0, 0.0)
            return wire.Snapshot(
                self.state, self.mode, self.cmdnum, self.pose_now(), velocity, self.error,
                self.warning, self.enabled, self.collision_sensitivity, self.teach_sensitivity,
                self.tcp_load, int(now * 1e6),
            )  # fmt: skip

    @property
    def cmdnum(self) -> int:
        return len(self.queue) + (1 if self.current is not None else 0)

    def pose_now(self) -> tuple:
        """The TCP pose (mm, rad) now; call with the lock held, after advance()."""
        return self.line.pose(self.clock()) if self.line is not None else self.rest

    def advance(self, now: float) -> None:
        """Bring the motion up to `now`: finish lines, start queued ones, trip collisions."""
        self._check_collision(now)
        while self.line is not None and self.line.t_end <= now:
            line, move = self.line, self.current
            self.rest, self.line, self.current = line.pose(line.t_end), None, None
            if not line.halted and move is not None:
                us = int(line.t_end * 1e6)
                self._outbox += [(s, wire.feedback(t, p, r, 0, us)) for s, t, p, r in move.feedback]
            if self.queue and self.state == 1:
                self._start(self.queue.popleft(), line.t_end)
                self._check_collision(now)
        if self.line is None and self.state == 1:
            self.state = 2

    def halt(self, now: float, error: int = 0, stopped: bool = True) -> None:
        """Decelerate to rest and drop the queue; state 4 and `error` latched if given.

        `stopped`: a stop or a fault, where config_*gpio_reset_when_stop decides whether
        the outputs drop (a mode change or a disable halts without that).
        """
        if self.line is not None:
            # known now, not only once a later advance() passes it: a reader asking a few
            # ms into the ramp-down must not see "never stopped"
            self.halted_at = self.line.halt(now, STOP_DECEL_MM_S2)
        self.queue.clear()
        self.current = None
        self.state = 4
        if error:
            self.error = error
        if stopped and self.reset_outputs_when_stopped[0]:
            self.cgpio = [0] * 16
        if stopped and self.reset_outputs_when_stopped[1]:
            self.tgpio = [0] * 5

    # --- motion ------------------------------------------------------------------------

    def _start(self, move: Move, t0: float) -> None:
        # from where the TCP is: a halt may still be ramping down when the next line comes
        start = self.line.pose(t0) if self.line is not None else self.rest
        self.current = move
        self.line = Line(start, wire.finite(move.target, start), move.speed, move.accel, t0)
        self.state = 1

    def _check_collision(self, now: float) -> None:
        if self.collision is None or self.line is None or self.line.halted:
            return
        after_mm, after_s, code = self.collision
        s, _ = self.line.at(now)
        if (after_mm is not None and s >= after_mm) or (
            after_s is not None and now - self.line.t0 >= after_s
        ):
            self.collision = None
            self.halt(now, error=code)

    def _status(self) -> int:
        status = wire.STATUS_ERROR if self.error else 0
        status |= wire.STATUS_WARNING if self.warning else 0
        if not self._can_move():
            status |= wire.STATUS_CANNOT_MOVE
        return status

    def _can_move(self) -> bool:
        return self.enabled and not self.error and self.state in (0, 1, 2)

    def _move_line(self, p: bytes) -> bytes:
        values = struct.unpack_from("<10f", p)
        check_only = p[42] if len(p) > 42 else 0
        if check_only:
            return bytes(3)
        move = Move(values[:6], values[6], values[7])
        if not self._can_move() or self.mode != 0:
            return bytes(3)  # the status byte already says "cannot move"
        if self.clock() - self.ready_since < IGNORE_MOVES_WITHIN_S:
            self.ignored_moves.append(move)
            return bytes(3)
        if self.feedback_mask & wire.FEEDBACK_MOTION_FINISH:
            move.feedback.append(self._caller)
        self.moves.append(move)
        self.queue.append(move)
        if self.current is None:
            self._start(self.queue.popleft(), self.clock())
        return bytes(3)

    def _feedback_check(self, p: bytes) -> bytes:
        """FEEDBACK_CHECK: "tell me when everything queued so far is done"."""
        last = self.queue[-1] if self.queue else self.current
        if last is not None:
            last.feedback.append(self._caller)
        else:
            send, trans_id, prot_id, register = self._caller
            us = int(self.clock() * 1e6)
            self._outbox.append((send, wire.feedback(trans_id, prot_id, register, 0, us)))
        return b""

    def _servo(self, p: bytes) -> bytes:
        if self.mode == 1 and self._can_move():
            self.rest = wire.finite(struct.unpack_from("<6f", p), self.rest)
        return b""

    # --- registers ---------------------------------------------------------------------

    def _get_version(self, p: bytes) -> bytes:
        return self.version.encode()[:39].ljust(40, b"\0")

    def _get_sn(self, p: bytes) -> bytes:
        return f"{self.robot_sn}\0{self.box_sn}\0".encode().ljust(40, b"\0")

    def _motion_enable(self, p: bytes) -> bytes:
        self.enabled = bool(p[1]) if len(p) > 1 else True
        if not self.enabled:
            self.halt(self.clock(), stopped=False)
        return b""

    def _set_state(self, p: bytes) -> bytes:
        now, state = self.clock(), p[0]
        if state == 4:
            self.halt(now)
        elif state == 0 and self.enabled and not self.error:
            self.state = 1 if self.current is not None else 2
            self.ready_since = now
        return b""

    def guide(self, pose: tuple) -> None:
        """An operator moves the arm by hand to `pose` (mm, degrees): manual mode only."""
        with self.lock:
            if self.mode != 2:
                raise RuntimeError(f"the arm is in mode {self.mode}, not manual mode (2)")
            self.rest = tuple(pose[:3]) + tuple(math.radians(a) for a in pose[3:])

    def _set_mode(self, p: bytes) -> bytes:
        self.halt(self.clock(), stopped=False)
        self.mode = p[0]
        self.state = 4 if self.error else 5  # a new mode needs set_state(0)
        return b""

    def _clean_error(self, p: bytes) -> bytes:
        self.error = 0
        return b""

    def _clean_warning(self, p: bytes) -> bytes:
        self.warning = 0
        return b""

    def _set_load(self, p: bytes) -> bytes:
        self.tcp_load = struct.unpack_from("<4f", p)
        self._needs_state_0()
        return b""

    def _set_collision(self, p: bytes) -> bytes:
        self.collision_sensitivity = p[0]
        self._needs_state_0()
        return b""

    def _set_teach(self, p: bytes) -> bytes:
        self.teach_sensitivity = p[0]
        return b""

    def _needs_state_0(self) -> None:
        if not self.error and self.current is None:
            self.state = 5

    def _joints(self, p: bytes) -> bytes:
        groups = (p[0] & 0x0F) if p else 1
        return wire.floats(wire.JOINTS) * max(groups, 1)

    def _tgpio_write(self, p: bytes) -> bytes:
        _bid, address, value = struct.unpack_from(">BH", p) + struct.unpack_from("<f", p, 3)
        sync = bool(p[7]) if len(p) > 7 else None
        if address == 0x0A15:
            bits = int(value)
            for pin, (mask, on) in enumerate(_TGPIO_BITS):
                if bits & mask:
                    self.tgpio[pin] = int(bool(bits & on))
                    self.gpio_writes.append(GpioWrite("tool", pin, self.tgpio[pin], sync))
        return b""

    def _tgpio_read(self, p: bytes) -> bytes:
        return struct.pack(">i", 0)

    def _cgpio_write(self, p: bytes) -> bytes:
        words = struct.unpack_from(f">{len(p) // 2}H", p)
        sync = bool(p[-1]) if len(p) % 2 else None
        for bank, word in enumerate(words):  # word 0: CO0-7 (pins 0-7), word 1: DO0-7 (8-15)
            for bit in range(8):
                if word & (0x0100 << bit):
                    pin = bank * 8 + bit
                    self.cgpio[pin] = int(bool(word & (1 << bit)))
                    self.gpio_writes.append(GpioWrite("controller", pin, self.cgpio[pin], sync))
        return b""

    def _analog_write(self, pin: int, p: bytes) -> bytes:
        """AO0/AO1: a u16 of volts / 10 × 4095 (and a sync byte from firmware 2.4.101)."""
        (counts,) = struct.unpack_from(">H", p)
        self.analog[pin] = counts * 10.0 / 4095.0
        return b""

    def _io_reset(self, p: bytes) -> bytes:
        self.reset_outputs_when_stopped[p[0]] = bool(p[1])
        return b""

    def _feedback_type(self, p: bytes) -> bytes:
        self.feedback_mask = p[0]
        return b""
