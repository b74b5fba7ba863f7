"""The workspace box and the speed caps every sample of a motion is checked against."""

from dataclasses import dataclass

import numpy as np

from trajectories.profile import Trajectory

_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Workspace:
    """Axis-aligned box (mm, base frame) and TCP speed/acceleration caps."""

    x_mm: tuple[float, float]
    y_mm: tuple[float, float]
    z_mm: tuple[float, float]
    max_speed_mm_s: float
    max_acceleration_mm_s2: float


def find_violations(trajectory: Trajectory, workspace: Workspace) -> list[str]:
    """Every way `trajectory` breaks `workspace`, one line each; empty when it is safe."""
    problems = []
    p = trajectory.positions
    for axis, (low, high) in enumerate((workspace.x_mm, workspace.y_mm, workspace.z_mm)):
        outside = np.flatnonzero((p[:, axis] < low - _TOLERANCE) | (p[:, axis] > high + _TOLERANCE))
        if outside.size:
            i = int(outside[0])
            name = "xyz"[axis]
            problems.append(
                f"{name} = {p[i, axis]:.1f} mm at t = {trajectory.times[i]:.3f} s is outside "
                f"the workspace [{low:g}, {high:g}] mm"
            )
    speed = trajectory.peak_speed_mm_s
    if speed > workspace.max_speed_mm_s * (1 + 1e-3):
        problems.append(
            f"peak speed {speed:.1f} mm/s exceeds the cap of {workspace.max_speed_mm_s:g} mm/s"
        )
    if trajectory.acceleration_mm_s2 > workspace.max_acceleration_mm_s2:
        problems.append(
            f"acceleration {trajectory.acceleration_mm_s2:g} mm/s² exceeds the cap of "
            f"{workspace.max_acceleration_mm_s2:g} mm/s²"
        )
    return problems
