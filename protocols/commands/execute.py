"""Run a prepared session under the operator console or the headless progress bar.

Both run the runner in a worker thread and keep the main thread for the view and the
signals: SIGTERM and Ctrl-C stop the run safely (a second Ctrl-C forces the way out).
Every way out prints where the session is and the command that goes on with it.
"""

import signal
import threading
from collections.abc import Callable

from rich.console import Console
from rich.markup import escape

from protocols.progress import HeadlessProgress, summary_table
from protocols.results import RunFault, RunStopped, TrialResult
from protocols.runner import TrialRunner
from protocols.sessions import SessionRun
from rig.errors import RigError

EXIT_STOPPED = 130  # what a shell reports for a command ended by Ctrl-C
EXIT_FAULT = 1


def execute(run: SessionRun, console: Console, interactive: bool) -> int:
    """Connect, run the remaining trials, close, report; return the exit code."""
    runner, session = run.runner, run.session
    total = len(run.schedule.trials)
    with run.connected():
        restore = _stop_on_signals(runner)
        try:
            if interactive:
                error = _run_console(runner)
            else:
                error = _run_headless(runner, console, total, total - len(runner.trials))
        finally:
            restore()
    for p in run.close_problems:
        console.print(f"[yellow]warning:[/] {escape(p)}", soft_wrap=True)
    if runner.results:
        console.print(summary_table(runner.results))
    resume = f"rig run --resume {session.path}"
    if isinstance(error, RunStopped | RunFault):
        console.print(f"session: {session.path}", markup=False)
        if isinstance(error, RunStopped):
            console.print(
                f"[yellow]stopped:[/] {escape(str(error))}; the arm is stopped and the outputs "
                f"are safe. Trials recorded so far are in {escape(str(session.path))}.",
                soft_wrap=True,
            )
        else:
            bug = error.__cause__ is not None and not isinstance(error.__cause__, RigError)
            console.print(
                f"[bold red]fault:[/] {escape(str(error))}; the arm is stopped, the outputs are "
                "safe and the journal records why"
                + (" (with the traceback: this is a bug, please report it)" if bug else "")
                + ".",
                soft_wrap=True,
            )
        console.print(f"To go on: {resume}", soft_wrap=True, markup=False)
        return EXIT_STOPPED if isinstance(error, RunStopped) else EXIT_FAULT
    if error is not None:
        raise error
    failed = failed_qa(runner.results)
    if failed:
        console.print(
            f"[yellow]QA:[/] trial {', '.join(map(str, failed))} failed the quality gate; "
            f"`{escape(resume)}` runs {'it' if len(failed) == 1 else 'them'} again",
            soft_wrap=True,
        )
    console.print(f"session: {session.path}", markup=False)
    return 0


def failed_qa(results: list[TrialResult]) -> list[int]:
    """Trials whose newest attempt failed the quality gate."""
    latest = {r.index: r for r in results}  # a later attempt supersedes an earlier one
    return sorted(i for i, r in latest.items() if r.qa == "fail")


def _run_headless(
    runner: TrialRunner, console: Console, total: int, done: int
) -> BaseException | None:
    progress = HeadlessProgress(console, total, done)
    runner.observers.append(progress)
    outcome: dict[str, BaseException] = {}

    def work() -> None:
        try:
            runner.run()
        except BaseException as e:  # handed to the main thread, never swallowed
            outcome["error"] = e

    with progress:
        worker = threading.Thread(target=work, name="trial runner")
        worker.start()
        while worker.is_alive():
            worker.join(0.2)
    return outcome.get("error")


def _run_console(runner: TrialRunner) -> BaseException | None:
    from protocols.console import OperatorConsole

    app = OperatorConsole(runner)
    try:
        app.run()
    finally:
        app.stop_runner("the console closed")
    return app.error


def _stop_on_signals(runner: TrialRunner) -> Callable[[], None]:
    """SIGTERM and Ctrl-C stop the run safely; a second Ctrl-C forces the way out."""
    interrupts = []

    def on_signal(signum: int, _frame: object) -> None:
        if signum == signal.SIGINT:
            interrupts.append(signum)
            if len(interrupts) > 1:
                raise KeyboardInterrupt
        runner.request_stop("SIGTERM" if signum == signal.SIGTERM else "Ctrl-C")

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}

    def restore() -> None:
        for s, handler in previous.items():
            signal.signal(s, handler)

    return restore
