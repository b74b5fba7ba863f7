"""What the runner tells its observers: frozen updates, handled with `match`.

Observers (the console, the headless progress bar, tests) run on the runner's thread
and must return at once; the console only queues them for its own timer.
"""

from dataclasses import dataclass, field
from typing import Literal

from protocols.live import Decision
from protocols.requests import CHOICES, Choice
from protocols.results import TrialResult

Level = Literal["information", "warning", "error"]


@dataclass(frozen=True)
class PhaseChanged:
    """The runner entered `phase` (homing, seating, closing, pulling, post_roll, …)."""

    trial: int
    phase: str


@dataclass(frozen=True)
class TrialStarted:
    """An attempt at a trial began recording into `file`."""

    trial: int
    attempt: int
    total: int
    file: str
    pull: dict[str, float]
    duration_s: float
    specimen_id: str = ""


@dataclass(frozen=True)
class EventHappened:
    """Something went on /events (or would have, between trials: `recorded` is False)."""

    trial: int
    kind: str
    source: str
    detail: dict[str, str | float | int | bool]
    recorded: bool
    latency_ms: float | None = None  # release: the request to the magnet command, wall time


@dataclass(frozen=True)
class GraspStateChanged:
    """The online classifier decided on a new /board sample (`changed`: a new state)."""

    trial: int
    decision: Decision
    changed: bool


@dataclass(frozen=True)
class Notice:
    """A line for the operator."""

    text: str
    level: Level = "information"


@dataclass(frozen=True)
class Prompt:
    """The runner waits for a person to do `kind` (seat the tomato) and confirm."""

    kind: Literal["seat", "teach"]
    trial: int
    specimen_id: str = ""
    mount: str = ""  # where to tie the string: "fixed_point" or "magnet"


@dataclass(frozen=True)
class Question:
    """The runner waits for an answer (`RunnerRequests.answer`) after a stop or failed QA."""

    kind: Literal["stopped", "qa_review"]
    trial: int
    reason: str
    choices: tuple[Choice, ...] = CHOICES


@dataclass(frozen=True)
class TrialFinished:
    trial: int
    result: TrialResult


@dataclass(frozen=True)
class SessionFinished:
    results: list[TrialResult] = field(default_factory=list)


@dataclass(frozen=True)
class SessionStopped:
    """The run ended early: on request (`fault` False) or on a fault; the rig is safe."""

    reason: str
    fault: bool


Update = (
    PhaseChanged
    | TrialStarted
    | EventHappened
    | GraspStateChanged
    | Notice
    | Prompt
    | Question
    | TrialFinished
    | SessionFinished
    | SessionStopped
)
