"""What a run hands back: each attempt's result, and the two ways a run ends early."""

from dataclasses import dataclass, field

from acquisition import RecorderStats
from rig.errors import RigError


class RunStopped(RigError):
    """The run was stopped on request (operator, Ctrl-C, SIGTERM)."""


class RunFault(RigError):
    """A device, the recording or a watchdog failed; the rig was left stopped and safe."""


@dataclass
class TrialResult:
    """One attempt at one trial."""

    index: int
    status: str  # complete | aborted
    result: str  # final true state, "unlabelled" on the real rig, or "aborted"
    slipped: bool
    duration_s: float
    stats: RecorderStats | None  # None when the recording could not be finished
    gaps: int
    release_ns: int | None = None
    attempt: int = 1
    file: str = ""
    qa: str = ""  # pass | fail; "" for an aborted trial, which is not judged
    qa_reason: str = ""
    reason: str = ""
    notes: list[str] = field(default_factory=list)
    specimen_id: str = ""

    @property
    def good(self) -> bool:
        return self.status == "complete" and self.qa != "fail"


def describe(error: BaseException) -> str:
    """One line for the journal and the operator: our own errors say it all already."""
    if isinstance(error, RigError):
        return str(error)
    return f"{type(error).__name__}: {error}"
