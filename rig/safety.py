"""The one workspace and speed check that every motion goes through, in simulation too."""

from collections.abc import Callable

from rig.errors import LimitError
from trajectories import Trajectory, Workspace, find_violations

MotionCheck = Callable[[Trajectory], None]


def motion_check(workspace: Workspace) -> MotionCheck:
    """A check that raises LimitError for a trajectory that leaves `workspace`."""

    def check(trajectory: Trajectory) -> None:
        problems = find_violations(trajectory, workspace)
        if problems:
            raise LimitError(
                "refusing to move: "
                + "; ".join(problems)
                + ". Fix the pull ranges, the home pose or [workspace] in the rig file."
            )

    return check
