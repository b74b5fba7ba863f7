"""Pull sampling, time parametrisation and workspace checks: pure numpy, no hardware."""

from trajectories.pose import Pose
from trajectories.profile import Trajectory, plan_line
from trajectories.pulls import PullParameters, PullRanges, draw_pulls, pull_target
from trajectories.workspace import Workspace, find_violations

__all__ = [
    "Pose",
    "PullParameters",
    "PullRanges",
    "Trajectory",
    "Workspace",
    "draw_pulls",
    "find_violations",
    "plan_line",
    "pull_target",
]
