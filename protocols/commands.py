"""The runner's side door: thread-safe commands that it serves every 10 ms of session time."""

import queue
import time


class RunnerCommands:
    """Every method here only puts a command on a queue, so any thread may call it."""

    def __init__(self) -> None:
        self._commands: queue.SimpleQueue = queue.SimpleQueue()

    def request_release(self, source: str = "console") -> None:
        """Fire the release magnet now, if this is a pull of a protocol with a release."""
        self._commands.put(("release", source, time.monotonic_ns()))

    def request_stop(self, reason: str, ask: bool = False) -> None:
        """Stop the arm, make the outputs safe and abort the trial; `ask`: offer to go on."""
        self._commands.put(("stop", reason, ask))

    def request_pause(self) -> None:
        """Hold after the current trial until `request_resume`."""
        self._commands.put(("pause",))

    def request_resume(self) -> None:
        self._commands.put(("resume",))

    def mark(self, note: str, source: str = "console") -> None:
        """Write an operator's note on /events (and the journal)."""
        self._commands.put(("mark", note, source))

    def declare_specimen(self, tomato_id: str) -> None:
        """A new tomato: its id goes into the metadata of the trials from the next one on."""
        self._commands.put(("specimen", tomato_id))

    def confirm_seated(self) -> None:
        self._commands.put(("seated",))

    def answer(self, choice: str) -> None:
        """Answer the open question: `rerun`, `next` or `end`."""
        self._commands.put(("answer", choice))
