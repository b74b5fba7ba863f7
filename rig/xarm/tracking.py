"""When a controller-planned line has ended, and how, judged from the fast report frames.

`set_position(..., wait=False)` returns as soon as the controller has queued the line, so
completion is read from the reports: the controller shows state 1 (moving) and a non-zero
command count while it executes, state 2 and count 0 when it is done, state 4 when it was
stopped. Only frames received after the command was acknowledged count, so a report that
was already on the wire cannot end the motion before it began.
"""

import math
from dataclasses import dataclass, field
from enum import Enum

from rig.samples import ArmState
from rig.xarm.report import ReportFrame
from trajectories import Pose, Trajectory

STATE_NAMES = {
    0: "moving",
    1: "moving",
    2: "ready",
    3: "paused",
    4: "stopped",
    5: "mode_changed",
    6: "decelerating",
}
TARGET_TOLERANCE_MM = 0.5
ORIENTATION_TOLERANCE_DEG = 1.0
# A line so short that the controller never reports it as moving (or one it discarded)
# still ends: state 2 with nothing queued for this long after the acknowledgement.
IDLE_GRACE_S = 0.3
# After a stop the controller reports state 4 at once but the TCP still ramps down: the
# motion has ended when two reports in a row show the same position (or after REST_S).
REST_MM = 0.01
REST_S = 0.5
_MOVING_STATES = (0, 1, 3, 6)  # 0/1 moving, 3 paused (resumes), 6 decelerating
_STOPPED_STATES = (4, 5)


class Ending(Enum):
    REACHED = "reached"  # state 2 at the target
    SHORT = "short"  # state 2 but not at the target: discarded or cut short
    STOPPED = "stopped"  # state 4/5 after our own stop()
    HALTED = "halted"  # state 4/5 that we did not ask for: a controller fault
    TIMED_OUT = "timed_out"  # still moving past the deadline


@dataclass
class MotionWatch:
    """One line in flight: what was commanded and what the reports have shown since."""

    trajectory: Trajectory
    deadline_s: float  # time.monotonic()
    accepted_seq: int | None = None  # last frame seq seen when the command was acknowledged
    accepted_s: float = 0.0
    accepted_ns: int = 0  # session clock, the time origin of `commanded`
    seen_moving: bool = False
    stop_requested: bool = False
    ending: Ending | None = field(default=None, init=False)
    end_frame: ReportFrame | None = field(default=None, init=False)
    _previous: ReportFrame | None = field(default=None, init=False)
    _stopped_since: float | None = field(default=None, init=False)

    @property
    def target(self) -> Pose:
        return self.trajectory.end

    def accept(self, last_seq: int, now_s: float, now_ns: int) -> None:
        """The controller acknowledged the command; frames after `last_seq` count."""
        self.accepted_seq, self.accepted_s, self.accepted_ns = last_seq, now_s, now_ns

    def commanded(self, now_ns: int) -> Pose:
        """The host's plan at `now_ns` (the controller runs its own, jerk-limited one)."""
        if self.accepted_seq is None:
            return self.trajectory.start
        return self.trajectory.pose_at((now_ns - self.accepted_ns) / 1e9)

    def update(self, frame: ReportFrame) -> Ending | None:
        """Judge one frame; return how the motion ended, or None while it goes on."""
        if self.ending is not None:
            return self.ending
        if self.accepted_seq is None or frame.seq <= self.accepted_seq:
            return None
        ending = self._judge(frame, self._previous)
        self._previous = frame
        if ending is not None:
            self.ending, self.end_frame = ending, frame
        return ending

    def _judge(self, frame: ReportFrame, previous: ReportFrame | None) -> Ending | None:
        if frame.state in _STOPPED_STATES:
            if self._stopped_since is None:
                self._stopped_since = frame.received_s
            at_rest = (
                previous is not None and math.dist(frame.pose[:3], previous.pose[:3]) < REST_MM
            )
            if not at_rest and frame.received_s - self._stopped_since < REST_S:
                return None  # still ramping down
            return Ending.STOPPED if self.stop_requested else Ending.HALTED
        if frame.state in _MOVING_STATES or frame.cmdnum > 0:
            self.seen_moving = self.seen_moving or frame.state in _MOVING_STATES
            return Ending.TIMED_OUT if frame.received_s > self.deadline_s else None
        if not self.seen_moving and frame.received_s - self.accepted_s < IDLE_GRACE_S:
            return None
        return Ending.REACHED if at_pose(frame.pose, self.target) else Ending.SHORT


def at_pose(measured, target: Pose, tolerance_mm: float = TARGET_TOLERANCE_MM) -> bool:
    """True when `measured` (x, y, z, roll, pitch, yaw) is at `target` within tolerance."""
    return (
        distance_mm(measured, target) <= tolerance_mm
        and orientation_error_deg(measured, target) <= ORIENTATION_TOLERANCE_DEG
    )


def distance_mm(measured, target: Pose) -> float:
    return math.dist(measured[:3], target.as_list()[:3])


def orientation_error_deg(measured, target: Pose) -> float:
    """Largest roll/pitch/yaw difference, wrapped: 180° and -180° are the same roll."""
    return max(
        abs((m - t + 180.0) % 360.0 - 180.0)
        for m, t in zip(measured[3:], target.orientation, strict=True)
    )


def deadline_after(trajectory: Trajectory, now_s: float) -> float:
    """1.5 × the planned duration + 2 s, the margin an experienced xArm user gives."""
    return now_s + 1.5 * trajectory.duration_s + 2.0


def arm_state(frame: ReportFrame, commanded: Pose, error_code: int) -> ArmState:
    """The /arm/state message for one report frame."""
    return ArmState(
        pose=[round(v, 4) for v in frame.pose],
        commanded=[round(v, 4) for v in commanded.as_list()],
        state=STATE_NAMES.get(frame.state, f"state_{frame.state}"),
        error_code=error_code,
    )
