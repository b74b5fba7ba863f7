"""Straight-line motions with a TCP speed that never exceeds the requested cruise speed."""

from dataclasses import dataclass, field

import numpy as np

from trajectories.pose import Pose

SAMPLE_PERIOD_S = 0.001


@dataclass(frozen=True)
class Trajectory:
    """A straight line sampled at 1 kHz: times (s) and TCP positions (mm).

    Orientation is held constant. `planner` names what produced the timing.
    """

    start: Pose
    end: Pose
    speed_mm_s: float
    acceleration_mm_s2: float
    times: np.ndarray = field(repr=False)
    positions: np.ndarray = field(repr=False)
    planner: str = "trapezoid"

    @property
    def duration_s(self) -> float:
        return float(self.times[-1])

    @property
    def length_mm(self) -> float:
        return float(np.linalg.norm(self.end.position - self.start.position))

    def speeds(self) -> np.ndarray:
        """TCP speed (mm/s) at each sample, by finite differences."""
        if len(self.times) < 2:
            return np.zeros(len(self.times))
        v = np.gradient(self.positions, self.times, axis=0)
        return np.linalg.norm(v, axis=1)

    @property
    def peak_speed_mm_s(self) -> float:
        return float(self.speeds().max(initial=0.0))

    @property
    def peak_acceleration_mm_s2(self) -> float:
        if len(self.times) < 3:
            return 0.0
        return float(np.abs(np.gradient(self.speeds(), self.times)).max())

    def pose_at(self, t_s: float) -> Pose:
        """The commanded pose `t_s` seconds after the start (held at the ends)."""
        i = int(round(t_s / SAMPLE_PERIOD_S))
        i = min(max(i, 0), len(self.times) - 1)
        return self.end.with_position(self.positions[i])


def trapezoid_arc_length(length: float, speed: float, accel: float, t: np.ndarray) -> np.ndarray:
    """Arc length s(t) of a trapezoidal (or triangular) speed profile, closed form."""
    t_ramp = speed / accel
    if accel * t_ramp**2 > length:  # never reaches cruise: triangle
        t_ramp = np.sqrt(length / accel)
        speed = accel * t_ramp
    t_total = 2 * t_ramp + (length - accel * t_ramp**2) / speed
    t = np.clip(t, 0.0, t_total)
    s = np.where(
        t < t_ramp,
        0.5 * accel * t**2,
        np.where(
            t <= t_total - t_ramp,
            0.5 * accel * t_ramp**2 + speed * (t - t_ramp),
            length - 0.5 * accel * (t_total - t) ** 2,
        ),
    )
    return s


def trapezoid_duration(length: float, speed: float, accel: float) -> float:
    t_ramp = speed / accel
    if accel * t_ramp**2 > length:
        return 2 * float(np.sqrt(length / accel))
    return 2 * t_ramp + (length - accel * t_ramp**2) / speed


def plan_line(
    start: Pose, end: Pose, speed_mm_s: float, acceleration_mm_s2: float, use_toppra: bool = True
) -> Trajectory:
    """Time-parametrise the line start→end so that |v| ≤ speed and |a| ≤ acceleration.

    toppra is used where it is installed (arc length as an extra path coordinate gives an
    exact TCP speed bound); the closed-form trapezoid is the fallback and the answer for a
    zero-length move.
    """
    if speed_mm_s <= 0 or acceleration_mm_s2 <= 0:
        raise ValueError("speed and acceleration must be positive")
    p0, p1 = start.position, end.position
    length = float(np.linalg.norm(p1 - p0))
    if length < 1e-9:
        return Trajectory(start, end, speed_mm_s, acceleration_mm_s2, np.zeros(1), p0[None, :])
    if use_toppra:
        from trajectories.toppra_timing import toppra_arc_length

        timed = toppra_arc_length(length, speed_mm_s, acceleration_mm_s2)
        if timed is not None:
            t, s = timed
            positions = p0 + np.outer(s / length, p1 - p0)
            return Trajectory(
                start, end, speed_mm_s, acceleration_mm_s2, t, positions, planner="toppra"
            )
    duration = trapezoid_duration(length, speed_mm_s, acceleration_mm_s2)
    t = _grid(duration)
    s = trapezoid_arc_length(length, speed_mm_s, acceleration_mm_s2, t)
    positions = p0 + np.outer(s / length, p1 - p0)
    return Trajectory(start, end, speed_mm_s, acceleration_mm_s2, t, positions)


def _grid(duration: float) -> np.ndarray:
    n = int(np.ceil(duration / SAMPLE_PERIOD_S))
    t = np.arange(n + 1) * SAMPLE_PERIOD_S
    t[-1] = duration
    return t
