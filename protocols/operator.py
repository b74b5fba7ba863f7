"""Who stands at the rig during a session: a person at the console, or the simulated operator.

The runner asks the operator to seat each tomato and to take it away after the trial,
and asks questions (re-run, go on, end) only of an operator who answers them. The
release belongs to whoever watches the string: the person presses the console's button;
the simulated operator presses the same request itself.
"""

from collections.abc import Callable
from typing import Protocol

from protocols.requests import RunnerRequests
from protocols.spec import Mount
from rig.interfaces import SimulatedPerson

# the runner's wait for a person to say the tomato is seated (it keeps serving requests)
ConfirmSeating = Callable[[], None]


class Operator(Protocol):
    """The person at the rig, or whoever stands in for them."""

    @property
    def answers_questions(self) -> bool:
        """Whether someone answers after a stop or a failed quality gate.

        If not, a stop ends the run and a failed gate is journalled for `--resume`.
        """
        ...

    def attach(self, requests: RunnerRequests) -> None:
        """Called once before the run, with the runner's requests (the release button)."""

    def seat(self, trial: int, mount: Mount, confirm: ConfirmSeating) -> None:
        """Seat trial `trial`'s tomato with its string on `mount`; return once it is seated."""

    def unseat(self) -> None:
        """Take the tomato (or what is left of it) away after the trial."""


class SimulatedOperator:
    """The simulated rig's person: seats each tomato in the world and fires the release."""

    answers_questions = False

    def __init__(self, person: SimulatedPerson) -> None:
        self.person = person

    def attach(self, requests: RunnerRequests) -> None:
        self.person.press_release = requests.request_release

    def seat(self, trial: int, mount: Mount, confirm: ConfirmSeating) -> None:
        self.person.seat(trial, mount == "magnet")

    def unseat(self) -> None:
        self.person.unseat()


class PersonAtConsole:
    """A person at the operator console: fires the release and answers the runner's questions.

    On the real rig they seat each tomato and confirm it; on a simulated rig the
    simulated person (`stand_in`) seats it in the world, and the person only watches,
    releases and answers — unless `confirms_seating` asks them to confirm there too.
    """

    answers_questions = True

    def __init__(
        self, stand_in: SimulatedPerson | None = None, confirms_seating: bool | None = None
    ) -> None:
        self.stand_in = stand_in
        self.confirms_seating = stand_in is None if confirms_seating is None else confirms_seating

    def attach(self, requests: RunnerRequests) -> None:
        """The console's buttons send the person's requests; nothing to hold here."""

    def seat(self, trial: int, mount: Mount, confirm: ConfirmSeating) -> None:
        if self.confirms_seating:
            confirm()
        if self.stand_in is not None:
            self.stand_in.seat(trial, mount == "magnet")

    def unseat(self) -> None:
        if self.stand_in is not None:
            self.stand_in.unseat()


class Unattended:
    """Nobody at the rig: only for protocols that need no person (no `operator_steps`)."""

    answers_questions = False

    def attach(self, requests: RunnerRequests) -> None:
        """Nobody presses anything."""

    def seat(self, trial: int, mount: Mount, confirm: ConfirmSeating) -> None:
        """Nothing to seat: the protocol works on whatever the rig holds."""

    def unseat(self) -> None:
        """Nothing to take away."""
