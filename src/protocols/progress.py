"""The headless view of a run: a rich progress bar, then a summary table."""

from collections import Counter

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from protocols.runner import TrialResult


class HeadlessProgress:
    """Observer of a TrialRunner: trial k/N, phase, outcomes so far."""

    def __init__(self, console: Console, total: int, first_trial: int = 1) -> None:
        self.console = console
        self.outcomes: Counter[str] = Counter()
        self.progress = Progress(
            TextColumn("[bold]trial"),
            MofNCompleteColumn(),
            BarColumn(),
            TextColumn("{task.fields[phase]:<10}"),
            TextColumn("{task.fields[outcomes]}"),
            TimeElapsedColumn(),
            console=console,
            transient=False,
        )
        self.task = self.progress.add_task(
            "run", total=total, completed=first_trial - 1, phase="starting", outcomes=""
        )

    def __enter__(self) -> "HeadlessProgress":
        self.progress.start()
        return self

    def __exit__(self, *exc) -> None:
        self.progress.stop()

    def __call__(self, update: dict) -> None:
        if update["type"] == "phase":
            self.progress.update(self.task, phase=update["phase"])
        elif update["type"] == "trial_finished":
            result: TrialResult = update["result"]
            self.outcomes[result.result] += 1
            text = "  ".join(f"{k} {v}" for k, v in sorted(self.outcomes.items()))
            self.progress.update(self.task, advance=1, outcomes=text)


def summary_table(results: list[TrialResult]) -> Table:
    """One row per trial and a totals row: what the session recorded."""
    table = Table(title="session summary")
    for col in ("trial", "status", "outcome", "slip", "seconds", "messages", "dropped", "gaps"):
        table.add_column(
            col, justify="left" if col in ("status", "outcome") else "right", no_wrap=True
        )
    for r in results:
        table.add_row(
            str(r.index),
            r.status,
            r.result,
            "yes" if r.slipped else "",
            f"{r.duration_s:.2f}",
            str(sum(r.stats.messages.values())),
            str(sum(r.stats.dropped.values())),
            str(r.gaps),
        )
    counts = Counter(r.result for r in results)
    table.caption = "  ".join(f"{k}: {v}" for k, v in sorted(counts.items()))
    return table
