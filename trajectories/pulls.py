"""Per-trial pull parameters, drawn from the session seed before the first trial."""

from dataclasses import asdict, dataclass

import numpy as np

from trajectories.pose import Pose


@dataclass(frozen=True)
class PullRanges:
    """The ranges each trial's pull is drawn from (the paper's values by default)."""

    dx_mm: float = -180.0
    dy_mm: tuple[float, float] = (-40.0, 40.0)
    dz_mm: tuple[float, float] = (-15.0, 15.0)
    speed_mm_s: tuple[float, float] = (15.0, 25.0)
    acceleration_mm_s2: float = 200.0


@dataclass(frozen=True)
class PullParameters:
    """One trial's pull: the displacement from the start pose and the cruise speed."""

    dx_mm: float
    dy_mm: float
    dz_mm: float
    speed_mm_s: float
    acceleration_mm_s2: float

    @property
    def displacement(self) -> np.ndarray:
        return np.array([self.dx_mm, self.dy_mm, self.dz_mm])

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def draw_pulls(rng: np.random.Generator, ranges: PullRanges, n: int) -> list[PullParameters]:
    """Draw `n` pulls: Y, Z and speed uniform in their ranges, X fixed."""
    dy = rng.uniform(*ranges.dy_mm, size=n)
    dz = rng.uniform(*ranges.dz_mm, size=n)
    speed = rng.uniform(*ranges.speed_mm_s, size=n)
    return [
        PullParameters(
            dx_mm=ranges.dx_mm,
            dy_mm=round(float(dy[i]), 3),
            dz_mm=round(float(dz[i]), 3),
            speed_mm_s=round(float(speed[i]), 3),
            acceleration_mm_s2=ranges.acceleration_mm_s2,
        )
        for i in range(n)
    ]


def pull_target(start: Pose, pull: PullParameters) -> Pose:
    """The pull's final pose: the start displaced by the pull, orientation held.

    The tool axis stays along the fingers, which point at the stand (+X): the pull runs
    mostly along it, as in the paper's rig; its Y and Z components tilt the string.
    """
    return start.with_position(start.position + pull.displacement)
