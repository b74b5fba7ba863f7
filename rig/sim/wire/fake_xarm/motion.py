"""The fake controller's TCP: straight lines on a trapezoidal speed profile, and halts.

Time is `time.monotonic()` seconds; positions mm, orientations radians (the wire's units).
A real xArm limits jerk as well, which rounds the profile's corners; the fake does not,
so its ramps are the ideal v/a. Orientation turns along the shortest way, in step with
the distance covered.
"""

import math
from dataclasses import dataclass

Pose6 = tuple[float, float, float, float, float, float]


@dataclass(frozen=True, slots=True)
class Piece:
    """From `t0` on: distance s0 + v0·dt + a·dt²/2 along the line."""

    t0: float
    s0: float
    v0: float
    a: float

    def at(self, t: float) -> tuple[float, float]:
        dt = t - self.t0
        return self.s0 + self.v0 * dt + 0.5 * self.a * dt * dt, self.v0 + self.a * dt


class Line:
    """One straight line from `start` to `end` at cruise `speed` and `accel`, from `t0`."""

    def __init__(self, start: Pose6, end: Pose6, speed: float, accel: float, t0: float) -> None:
        self.start, self.end = start, end
        self.speed, self.accel = speed, accel
        self.t0 = t0
        self.length = math.dist(start[:3], end[:3])
        self._turn = [_wrap(e - s) for s, e in zip(start[3:], end[3:], strict=True)]
        self.pieces, self.t_end = _trapezoid(self.length, speed, accel, t0)
        self.s_end = self.length
        self.halted = False

    def at(self, t: float) -> tuple[float, float]:
        """Distance covered (mm) and speed (mm/s) at time `t`."""
        if t >= self.t_end or not self.pieces:
            return self.s_end, 0.0
        t = max(t, self.t0)
        piece = next(p for p in reversed(self.pieces) if p.t0 <= t)
        s, v = piece.at(t)
        return min(s, self.s_end), max(v, 0.0)

    def pose(self, t: float) -> Pose6:
        s, _ = self.at(t)
        f = s / self.length if self.length > 0 else 1.0
        x, y, z = (a + f * (b - a) for a, b in zip(self.start[:3], self.end[:3], strict=True))
        roll, pitch, yaw = (a + f * d for a, d in zip(self.start[3:], self._turn, strict=True))
        return (x, y, z, roll, pitch, yaw)

    def velocity(self, t: float) -> tuple[float, float, float]:
        _, v = self.at(t)
        if self.length == 0:
            return (0.0, 0.0, 0.0)
        vx, vy, vz = (
            v * (b - a) / self.length for a, b in zip(self.start[:3], self.end[:3], strict=True)
        )
        return (vx, vy, vz)

    def halt(self, t: float, decel: float) -> float:
        """Decelerate at `decel` from time `t` to rest; return when it comes to rest."""
        if self.halted or t >= self.t_end:
            return self.t_end  # already halting, or already at rest
        s, v = self.at(t)
        self.pieces = [p for p in self.pieces if p.t0 < t] + [Piece(t, s, v, -decel)]
        self.t_end = t + v / decel
        self.s_end = min(self.length, s + v * v / (2 * decel))
        self.halted = True
        return self.t_end


def _trapezoid(length: float, speed: float, accel: float, t0: float) -> tuple[list[Piece], float]:
    if length <= 0 or speed <= 0 or accel <= 0:
        return [], t0
    t_ramp = speed / accel
    if accel * t_ramp**2 > length:  # never reaches cruise: a triangle
        t_ramp = math.sqrt(length / accel)
        speed = accel * t_ramp
    ramp = 0.5 * accel * t_ramp**2
    t_cruise = (length - 2 * ramp) / speed
    pieces = [
        Piece(t0, 0.0, 0.0, accel),
        Piece(t0 + t_ramp, ramp, speed, 0.0),
        Piece(t0 + t_ramp + t_cruise, length - ramp, speed, -accel),
    ]
    return pieces, t0 + 2 * t_ramp + t_cruise


def _wrap(angle: float) -> float:
    """An angle in [-π, π)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi
