"""What other threads ask of the runner: frozen requests, served every 10 ms of session time.

The console, the headless view, signal handlers and the simulated operator never touch
the rig; they put one of these on the runner's queue (`RunnerRequests`), and the runner
serves it on its own thread between two ticks.
"""

import queue
import time
from dataclasses import dataclass, field
from typing import Literal

Choice = Literal["rerun", "next", "end"]
# answers to the runner's questions after a stop or a failed quality gate
CHOICES: tuple[Choice, ...] = ("rerun", "next", "end")


@dataclass(frozen=True)
class Release:
    """Fire the release magnet now, if this is a pull of a protocol with a release."""

    source: str
    requested_monotonic_ns: int = field(default_factory=time.monotonic_ns)


@dataclass(frozen=True)
class Stop:
    """Stop the arm, make the outputs safe and abort the trial; `ask`: offer to go on."""

    reason: str
    ask: bool = False


@dataclass(frozen=True)
class Pause:
    """Hold after the current trial until `Resume`."""


@dataclass(frozen=True)
class Resume:
    """Go on after a `Pause`."""


@dataclass(frozen=True)
class Mark:
    """An operator's note, on /events while a trial records and in the journal always."""

    note: str
    source: str = "console"


@dataclass(frozen=True)
class DeclareSpecimen:
    """A new tomato: its id goes into the metadata of the trials from the next one on."""

    specimen_id: str


@dataclass(frozen=True)
class ConfirmSeated:
    """The person at the rig has seated the tomato."""


@dataclass(frozen=True)
class Answer:
    """The answer to the open question: `rerun`, `next` or `end`."""

    choice: Choice


Request = Release | Stop | Pause | Resume | Mark | DeclareSpecimen | ConfirmSeated | Answer


class RunnerRequests:
    """The runner's side door: every method only puts a request on a queue, so any thread may."""

    def __init__(self) -> None:
        self._requests: queue.SimpleQueue[Request] = queue.SimpleQueue()

    def request_release(self, source: str = "console") -> None:
        self._requests.put(Release(source))

    def request_stop(self, reason: str, ask: bool = False) -> None:
        self._requests.put(Stop(reason, ask))

    def request_pause(self) -> None:
        self._requests.put(Pause())

    def request_resume(self) -> None:
        self._requests.put(Resume())

    def mark(self, note: str, source: str = "console") -> None:
        self._requests.put(Mark(note, source))

    def declare_specimen(self, specimen_id: str) -> None:
        self._requests.put(DeclareSpecimen(specimen_id))

    def confirm_seated(self) -> None:
        self._requests.put(ConfirmSeated())

    def answer(self, choice: Choice) -> None:
        if choice not in CHOICES:
            raise ValueError(f"answer one of {', '.join(CHOICES)}, not {choice!r}")
        self._requests.put(Answer(choice))
