"""The xArm6 over the unmodified xarm-python-sdk: an `Arm`, and the `Stream` of /arm/state.

Each pull is one controller-planned straight line (`set_position` with the drawn speed
and acceleration, `wait=False`; docs/decisions/0003-xarm-pull-execution.md says why).
A reader thread of our own (`rig.streaming.ThreadedDevice`) follows the fast report
socket: it publishes /arm/state, decides when the line has ended, and turns a stop we did
not ask for into `fault`.
"""

import threading
import time
from collections.abc import Callable
from typing import Literal, TypeGuard

from rig.errors import ConfigError, LimitError, NotConnectedError, RigError
from rig.features import Feature
from rig.interfaces import Clock
from rig.safety import MotionCheck
from rig.samples import ArmState, Sample
from rig.streaming import ThreadedDevice
from rig.xarm import sdk
from rig.xarm.errors import XArmError, link_lost
from rig.xarm.report import RATES_HZ, ReportFrame, ReportSocket
from rig.xarm.tracking import Ending, MotionWatch, arm_state, deadline_after, distance_mm
from trajectories import Pose, Trajectory, plan_line

START_TOLERANCE_MM = 2.0
READY_DELAY_S = 0.1  # SDK issue #59: a move sent sooner after set_state(0) is ignored
_WAIT_S = 3.0


class XArm(ThreadedDevice[ReportSocket]):
    """A uFactory xArm6 on `ip`, following checked straight lines; publishes /arm/state.

    `fault` holds the exception that ended the last motion (a controller error such as
    C31, a lost link, a timeout) or that a subscriber of /arm/state raised. It is raised
    from the next `is_moving` poll (once, which then reads False), from every `move()` and
    every `check()` until `clear_fault()` or `reconnect()`. `control_port` is the
    controller's (502); a simulated controller may listen on another.
    """

    topic = "/arm/state"
    message_type = ArmState
    name = "xArm"
    features = (
        Feature("pose", "float64", (6,), "mm|deg", "measured TCP pose x, y, z, roll, pitch, yaw"),
        Feature("commanded", "float64", (6,), "mm|deg", "commanded TCP pose (the host's plan)"),
    )

    def __init__(
        self,
        ip: str,
        motion_check: MotionCheck,
        clock: Clock,
        home: Pose | None = None,
        collision_sensitivity: int = 3,
        tcp_load_kg: float = 0.35,
        tcp_load_com_mm: tuple[float, float, float] = (0.0, 0.0, 40.0),
        report_port: Literal[30003, 30000] = 30003,
        control_port: int = sdk.CONTROL_PORT,
    ) -> None:
        super().__init__()
        if report_port not in RATES_HZ:
            raise ConfigError(
                f"arm.report_port must be 30003 (100 Hz) or 30000 (250 Hz), not {report_port}"
            )
        if not 0 <= collision_sensitivity <= 5:
            raise ConfigError(
                f"arm.collision_sensitivity must be 0..5, not {collision_sensitivity}"
            )
        self.ip = ip
        self.home = home
        self.clock = clock
        self.collision_sensitivity = int(collision_sensitivity)
        self.tcp_load_kg = float(tcp_load_kg)
        self.tcp_load_com_mm = tuple(float(v) for v in tcp_load_com_mm)
        self.report_port = report_port
        self.control_port = control_port
        self.rate_hz = RATES_HZ[report_port]
        self._check = motion_check
        self._lock = threading.Lock()
        self._frames = threading.Condition(self._lock)
        self._api = None
        self._info: dict[str, str] = {}
        self._latest: ReportFrame | None = None
        self._motion: MotionWatch | None = None
        self._last_target: Pose | None = None
        self._fault_polled = False
        self._reports = self._moves = self._faults = 0

    # --- lifecycle ---------------------------------------------------------------------
    # connect(): open the SDK and the report socket, start the reader, then the start-up
    # sequence (enable, position mode, payload, collision sensitivity): ready to move

    def close(self) -> None:
        """Stop a motion (queued moves outlive the script: issue #122); disconnect."""
        if not self._connected:
            return
        try:
            with self._lock:
                frame, fault = self._latest, self.fault
            moving = self._motion is not None or (frame and frame.state in (0, 1, 3))
            if moving and not _is_link_fault(fault):
                self.stop()
        finally:
            super().close()

    def reconnect(self) -> None:
        """Drop the SDK connection and connect afresh; only between trials, operator confirmed.

        Subscribers of /arm/state stay subscribed.
        """
        self._connected = False
        self._close()
        self.connect()

    def clear_fault(self) -> None:
        """Clear a controller fault (C31) and make the arm ready; the operator confirms first."""
        api = self._require()
        fault = self.fault
        if _is_link_fault(fault):
            raise fault
        sdk.enable(api)
        self._make_ready(api)
        with self._lock:
            self._clear_fault()
            self._fault_polled = False

    @property
    def sdk(self):
        """The connected `XArmAPI`, for `XArmOutput`, which shares this connection."""
        return self._require()

    def info(self) -> dict[str, str]:
        """Firmware version, serial numbers and SDK version, read at connect (empty before)."""
        return dict(self._info)

    def describe(self) -> str:
        """The controller found (firmware, serial numbers), the SDK, and the report stream."""
        info = self._info
        if not info:
            return f"xArm at {self.ip} (control port {self.control_port}), not connected"
        return (
            f"xArm at {self.ip}: firmware {info['firmware']}, robot {info['robot_sn']}, "
            f"control box {info['control_box_sn']}, {info['axis']} axes; "
            f"xarm-python-sdk {info['sdk']}; /arm/state from port {self.report_port} at "
            f"{self.rate_hz:g} Hz"
        )

    def stats(self) -> dict[str, int]:
        """Reports read, lines sent to the controller, and faults stored."""
        return {"reports": self._reports, "moves": self._moves, "faults": self._faults}

    # --- motion ------------------------------------------------------------------------

    def move(self, trajectory: Trajectory) -> None:
        """Start the controller-planned line to `trajectory.end` at its speed; returns at once."""
        api = self._require()
        self._check(trajectory)  # LimitError before a single byte goes to the controller
        with self._lock:
            self._raise_pending(for_move=True)
            if self._motion is not None:
                raise RigError("the xArm is still moving: wait for is_moving to be False")
        sdk.raise_controller_error(api, "refusing to move")
        frame = self._wait_frame(lambda f: True)
        if frame.state in (0, 1, 3, 6) or frame.cmdnum > 0:
            raise XArmError(9, "sdk", "the controller is still executing another motion")
        offset = distance_mm(frame.pose, trajectory.start)
        if offset > START_TOLERANCE_MM:
            raise LimitError(
                f"refusing to move: the arm is {offset:.1f} mm from the trajectory's start, so "
                "the controller's line would leave the checked path; home the arm first"
            )
        if frame.state != 2:
            self._make_ready(api)
        watch = MotionWatch(trajectory, deadline_after(trajectory, time.monotonic()))
        with self._lock:
            self._motion = watch
        end = trajectory.end
        code = api.set_position(
            end.x, end.y, end.z, end.roll, end.pitch, end.yaw,
            speed=trajectory.speed_mm_s,  # always explicit: omitted ones reuse the last call's
            mvacc=trajectory.acceleration_mm_s2,
            wait=False,
        )  # fmt: skip
        with self._lock:
            if code != 0:
                self._motion = None
                raise sdk.sdk_error(code, "set_position")
            last_seq = self._latest.seq if self._latest else 0
            watch.accept(last_seq, time.monotonic(), self.clock.now_ns())
            self._last_target = end
            self._moves += 1

    @property
    def is_moving(self) -> bool:
        """True until the reports show the line ended; raises the fault that ended it."""
        if self._api is None:
            return False
        with self._lock:
            if self.fault is None and not self._api.connected:
                self._store_fault(link_lost("the SDK's control socket closed"))
            self._raise_pending(for_move=False)
            return self._motion is not None

    def stop(self) -> None:
        """set_state(4), from any thread: the controller decelerates and drops queued moves."""
        api = self._api
        if api is None:
            return  # never connected, or closed: nothing of ours is moving
        with self._lock:
            if self._motion is not None:
                self._motion.stop_requested = True
        code = api.set_state(4)
        if code != 0:
            raise XArmError(
                code,
                "sdk",
                "could not stop the arm (set_state(4))",
                hint="press the E-stop now; then check the link and reconnect",
            )

    def free_drive(self, on: bool) -> None:
        """Manual mode (set_mode(2), set_state(0)): the controller holds the arm against
        gravity and the operator moves it by hand; off, position mode (set_mode(0)) and
        ready to move again. Never while a motion of ours runs."""
        api = self._require()
        with self._lock:
            if on and self._motion is not None:
                raise RigError("the xArm is moving: stop it before free-drive")
        if on:
            sdk.call("set_mode(2) (manual mode)", api.set_mode, 2)
            sdk.call("set_state(0)", api.set_state, 0)
        else:
            sdk.call("set_mode(0) (position mode)", api.set_mode, 0)
            self._make_ready(api)

    def pose(self) -> Pose:
        """The measured TCP pose from the latest report (mm, degrees)."""
        self._require()
        return Pose(*self._wait_frame(lambda f: True).pose)

    def go_home(self, speed_mm_s: float, acceleration_mm_s2: float) -> None:
        """Start a checked line from where the arm is to the home pose (after recovery)."""
        if self.home is None:
            raise ConfigError("this XArm was made without a home pose: pass home=")
        self.move(plan_line(self.pose(), self.home, speed_mm_s, acceleration_mm_s2))

    # --- the reader (see rig.streaming.ThreadedDevice) ---------------------------------

    def _open_transport(self) -> ReportSocket:
        api = sdk.open_sdk(self.ip, self.control_port)
        try:
            report = ReportSocket(self.ip, self.report_port, self.clock.now_ns).open()
        except BaseException:
            api.disconnect()
            raise
        self._api = api
        self._info = {"ip": self.ip, **sdk.describe(api), "report_port": str(self.report_port)}
        return report

    def _open(self) -> None:
        try:
            super()._open()
        except BaseException:
            self._disconnect()
            raise

    def _await_ready(self, report: ReportSocket) -> None:
        self._start_up()

    def _read_once(self, report: ReportSocket, stop: threading.Event) -> None:
        frame = report.read_frame(stop)
        if frame is not None:
            self._on_frame(frame)

    def _interrupt(self, report: ReportSocket) -> None:
        report.interrupt()

    def _release(self, report: ReportSocket) -> None:
        report.close()

    def _close(self) -> None:
        super()._close()
        self._disconnect()

    def _disconnect(self) -> None:
        api = self._api
        if api is not None:
            api.disconnect()
        with self._lock:
            self._api = None
            self._latest = None
            self._motion = None
            self._fault_polled = False
            self._frames.notify_all()

    def _fail(self, error: BaseException) -> None:
        """The report reader ended (EOF, a second of silence, a bad frame): no motion is
        followed any more, and whoever waits for a frame hears of it at once."""
        with self._lock:
            self._motion = None
            self._store_fault(error)
            self._frames.notify_all()

    def _store_fault(self, fault: BaseException) -> bool:
        """Store the first fault; the caller holds the lock."""
        if not super()._store_fault(fault):
            return False
        self._fault_polled = False
        self._faults += 1
        return True

    # --- start-up ----------------------------------------------------------------------

    def _start_up(self) -> None:
        api = self._api
        frame = self._wait_frame(lambda f: True)
        if frame.state in (0, 1, 3, 6) or frame.cmdnum > 0:
            # a motion queued before a lost link or a crashed script is still running
            sdk.call("set_state(4) of a leftover motion", api.set_state, 4)
        sdk.enable(api)
        sdk.call("set_tcp_load", api.set_tcp_load, self.tcp_load_kg, list(self.tcp_load_com_mm))
        # both of these leave the controller in state 5; _make_ready sets state 0 again
        sdk.call(
            "set_collision_sensitivity", api.set_collision_sensitivity, self.collision_sensitivity
        )
        self._make_ready(api)

    def _make_ready(self, api) -> None:
        """set_state(0), then wait for a report that shows state 2 at least 0.1 s later."""
        with self._lock:
            seq = self._latest.seq if self._latest else 0
        sdk.call("set_state(0)", api.set_state, 0)
        after = time.monotonic() + READY_DELAY_S
        # a fresh frame (seq) taken after the delay: neither a report already on the wire
        # nor a slow controller can let the first move through too early
        frame = self._wait_frame(lambda f: f.seq > seq and f.received_s >= after and f.state == 2)
        if frame is None:
            sdk.raise_controller_error(api, "the arm did not become ready")
            state = self._latest.state if self._latest else "unknown"
            raise XArmError(
                9, "sdk", f"the arm did not become ready after set_state(0) (state {state})"
            )
        sdk.raise_controller_error(api, "after enabling the arm")

    # --- the reader thread -------------------------------------------------------------

    def _on_frame(self, frame: ReportFrame) -> None:
        self._reports += 1
        with self._lock:
            self._latest = frame
            self._frames.notify_all()
            watch = self._motion
            ending = watch.update(frame) if watch is not None else None
        if ending is not None:
            self._finish(watch, ending)
        self._publish_state(frame, watch if ending is None else None)

    def _finish(self, watch: MotionWatch, ending: Ending) -> None:
        fault = None
        if ending is Ending.HALTED:
            fault = sdk.halt_reason(self._api)
        elif ending is Ending.SHORT:
            missed = distance_mm(watch.end_frame.pose, watch.target)
            fault = XArmError(
                10,
                "sdk",
                f"the line ended {missed:.1f} mm from its target (cut short or discarded)",
                hint="check the arm and xArm Studio for another client; home before the next trial",
            )
        elif ending is Ending.TIMED_OUT:
            self._api.set_state(4)
            fault = XArmError(
                100, "sdk", "the line was still running 1.5 × its planned time + 2 s later"
            )
        with self._lock:
            if self._motion is watch:
                self._motion = None
            if fault is not None:
                self._store_fault(fault)

    def _publish_state(self, frame: ReportFrame, watch: MotionWatch | None) -> None:
        if not self.has_subscribers:
            return
        fault = self.fault
        if watch is not None:
            commanded = watch.commanded(frame.received_ns)
        else:
            commanded = self._last_target or Pose(*frame.pose)
        error = self._api.error_code if self._api is not None else 0  # the SDK's 5 Hz cache
        if isinstance(fault, XArmError) and fault.source == "controller":
            error = fault.code
        payload = arm_state(frame, commanded, int(error))
        sample = Sample(self.topic, frame.received_ns, frame.received_ns, payload)
        try:
            self._publish(sample)
        except Exception as e:  # noqa: BLE001 - kept for the runner; the reader keeps watching
            with self._lock:
                self._store_fault(e)

    # --- helpers -----------------------------------------------------------------------

    def _require(self):
        if self._api is None:
            raise NotConnectedError(self.name)
        return self._api

    def _raise_pending(self, for_move: bool) -> None:
        """Raise the stored fault (for `is_moving`, once); the caller holds the lock."""
        fault = self.fault
        if fault is not None and (for_move or not self._fault_polled):
            self._fault_polled = True
            raise fault

    def _wait_frame(self, predicate: Callable[[ReportFrame], bool]) -> ReportFrame | None:
        """The latest frame once it satisfies `predicate` (None after 3 s); raises a link fault."""

        def done() -> bool:
            latest = self._latest
            return _is_link_fault(self.fault) or (latest is not None and predicate(latest))

        with self._frames:
            self._frames.wait_for(done, timeout=_WAIT_S)
            fault = self.fault
            if _is_link_fault(fault):
                raise fault
            if self._latest is None:
                raise link_lost(f"no report on port {self.report_port} within {_WAIT_S:g} s")
            return self._latest if predicate(self._latest) else None


def _is_link_fault(fault: BaseException | None) -> TypeGuard[XArmError]:
    return isinstance(fault, XArmError) and fault.source == "sdk" and fault.code == -1
