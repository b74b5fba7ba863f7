"""The whole session's trials, drawn from the seed and checked before trial 1."""

from dataclasses import dataclass, field

import numpy as np

from acquisition import PlannedTrial
from protocols.spec import Mount, TrialSpec
from rig.config import RigConfig
from rig.errors import ConfigError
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
    mount: Mount | None = None  # drawn for this trial (a `mixed` protocol); else None
    # the pressure regulator's setting drawn for this trial, fraction of the working
    # pressure (a protocol with a `light_grip_share`); else None: the regulator untouched
    grip: float | None = None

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
            mount=self.mount,
            grip_fraction=self.grip,
        )


@dataclass(frozen=True)
class Schedule:
    protocol: str
    seed: int
    trials: list[ScheduledTrial]

    def as_record(self) -> list[PlannedTrial]:
        return [t.as_record() for t in self.trials]


def draw_mounts(seed: int, n: int, magnet_fraction: float) -> list[Mount]:
    """Each trial's mount for a `mixed` protocol: round(n × `magnet_fraction`) trials on
    the magnet, the rest on the fixed point, in an order drawn from the session seed (a
    stream of its own: the pulls and the specimens draw what they drew before)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2])
    magnets = int(round(n * magnet_fraction))
    magnet: Mount = "magnet"
    fixed_point: Mount = "fixed_point"
    order = [magnet] * magnets + [fixed_point] * (n - magnets)
    return [order[i] for i in rng.permutation(n)]


def draw_grips(seed: int, n: int, light_share: float, light_fraction: float) -> list[float]:
    """Each trial's regulator setting for a protocol that draws its grip: round(n ×
    `light_share`) trials at `light_fraction` of the working pressure, the rest at 1.0, in
    an order drawn from the session seed (a stream of its own, like the mounts')."""
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(4)[3])
    light = int(round(n * light_share))
    order = [light_fraction] * light + [1.0] * (n - light)
    return [order[i] for i in rng.permutation(n)]


def _check_regulator(config: RigConfig, spec: TrialSpec) -> None:
    if config.outputs.pressure is None:
        raise ConfigError(
            f"the {spec.name} protocol closes the gripper at {spec.light_grip_fraction:g} of "
            "the working pressure in some trials, through the pressure regulator, and this "
            "rig file has none: add an [outputs.pressure] table (docs/protocols.md)"
        )


def build_schedule(
    config: RigConfig,
    protocol: str,
    n: int,
    seed: int,
    specimens: list[dict] | None = None,
    spec: TrialSpec | None = None,
) -> Schedule:
    """Draw and plan `n` trials; every motion is checked against the workspace here.

    `spec`, the protocol's, decides each trial's mount where it is `mixed`. A LimitError
    here means no trial would have started.
    """
    mounts: list[Mount | None] = [None] * n
    if spec is not None and spec.mixed:
        if config.is_simulated and config.sim.mount != "protocol":
            raise ConfigError(
                f"the {spec.name} protocol draws each trial's mount itself, but the rig "
                f'file\'s [sim] mount = "{config.sim.mount}" would override it: set '
                '[sim] mount = "protocol" (the default)'
            )
        mounts = list(draw_mounts(seed, n, spec.magnet_fraction))
    grips: list[float | None] = [None] * n
    if spec is not None and spec.draws_grip:
        _check_regulator(config, spec)
        grips = list(draw_grips(seed, n, spec.light_grip_share, spec.light_grip_fraction))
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
        specimen = specimens[i - 1] if specimens else None
        trials.append(ScheduledTrial(i, pull, out, back, specimen, mounts[i - 1], grips[i - 1]))
    return Schedule(protocol, seed, trials)
