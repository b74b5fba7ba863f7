"""A TCP pose in millimetres and degrees."""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Pose:
    """Position (mm) and roll/pitch/yaw (degrees), the xArm's own convention."""

    x: float
    y: float
    z: float
    roll: float = 180.0
    pitch: float = 0.0
    yaw: float = 0.0

    @property
    def position(self) -> np.ndarray:
        return np.array([self.x, self.y, self.z], dtype=float)

    @property
    def orientation(self) -> tuple[float, float, float]:
        return (self.roll, self.pitch, self.yaw)

    def with_position(self, xyz) -> "Pose":
        x, y, z = (float(v) for v in xyz)
        return Pose(x, y, z, self.roll, self.pitch, self.yaw)

    def as_list(self) -> list[float]:
        return [self.x, self.y, self.z, self.roll, self.pitch, self.yaw]
