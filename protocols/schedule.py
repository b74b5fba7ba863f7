"""The whole session's trials, drawn from the seed and checked before trial 1."""

from dataclasses import dataclass, field

import numpy as np

from acquisition import PlannedTrial
from rig.config import RigConfig
from rig.safety import motion_check
from trajectories import PullParameters, Trajectory, draw_pulls, plan_line, pull_target


def seed_streams(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """Independent generators for the pulls and for the simulated specimens."""
    pulls, specimens = np.random.SeedSequence(seed).spawn(2)
    return np.random.default_rng(pulls), np.random.default_rng(specimens)


@dataclass(frozen=True)
class ScheduledTrial:
    """One trial: its pull, the planned motions, and what the simulator will seat."""

    index: int
    pull: PullParameters
    pull_trajectory: Trajectory = field(repr=False)
    return_trajectory: Trajectory = field(repr=False)
    specimen: dict | None = None

    def as_record(self) -> PlannedTrial:
        t = self.pull_trajectory
        return PlannedTrial(
            index=self.index,
            pull=self.pull.as_dict(),
            target=t.end.as_list(),
            duration_s=round(t.duration_s, 4),
            peak_speed_mm_s=round(t.peak_speed_mm_s, 4),
            peak_acceleration_mm_s2=round(t.peak_acceleration_mm_s2, 3),
            planner=t.planner,
            specimen=self.specimen,
        )


@dataclass(frozen=True)
class Schedule:
    protocol: str
    seed: int
    trials: list[ScheduledTrial]

    def as_record(self) -> list[PlannedTrial]:
        return [t.as_record() for t in self.trials]


def build_schedule(
    config: RigConfig, protocol: str, n: int, seed: int, specimens: list[dict] | None = None
) -> Schedule:
    """Draw and plan `n` trials; every motion is checked against the workspace here.

    A LimitError here means no trial would have started.
    """
    pull_rng, _ = seed_streams(seed)
    pulls = draw_pulls(pull_rng, config.pull.to_ranges(), n)
    home = config.motion.home.to_pose()
    check = motion_check(config.workspace.to_workspace())
    trials = []
    for i, pull in enumerate(pulls, start=1):
        target = pull_target(home, pull)
        out = plan_line(home, target, pull.speed_mm_s, pull.acceleration_mm_s2)
        back = plan_line(
            target, home, config.motion.return_speed_mm_s, config.motion.return_acceleration_mm_s2
        )
        check(out)
        check(back)
        trials.append(ScheduledTrial(i, pull, out, back, specimens[i - 1] if specimens else None))
    return Schedule(protocol, seed, trials)
