"""The headless view of a run: a rich progress bar, then a summary table.

Piped into a file or a CI log, where the bar cannot redraw, it writes two lines a trial
instead, one as its pull starts and one as it ends, so a log shows how far a run got
(and in which trial a hung one stopped) before its summary.
"""

from collections import Counter

from rich import box
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from protocols.results import TrialResult
from protocols.updates import Notice, PhaseChanged, TrialFinished, Update


class HeadlessProgress:
    """Observer of a TrialRunner: trial k/N, phase, outcomes so far, warnings as they come."""

    def __init__(self, console: Console, total: int, completed: int = 0) -> None:
        self.console = console
        self.outcomes: Counter[str] = Counter()
        self.total = total
        self.writes_lines = not console.is_terminal  # a log: the bar only shows at the end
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
            "run", total=total, completed=completed, phase="starting", outcomes=""
        )

    def __enter__(self) -> "HeadlessProgress":
        self.progress.start()
        return self

    def __exit__(self, *exc) -> None:
        self.progress.stop()

    def __call__(self, update: Update) -> None:
        match update:
            case PhaseChanged(trial=trial, phase=phase):
                self.progress.update(self.task, phase=phase)
                if self.writes_lines and phase == "pulling":
                    line = f"trial {trial}/{self.total}: pulling"
                    self.progress.console.print(line, markup=False)
            case TrialFinished(result=result):
                if self.writes_lines:
                    self.progress.console.print(
                        f"trial {result.index}/{self.total}: {result.status}, {result.result}, "
                        f"{result.duration_s:.2f} s",
                        markup=False,
                    )
                self.outcomes[result.result] += 1
                if result.qa == "fail":
                    self.outcomes["qa fail"] += 1
                text = "  ".join(f"{k} {v}" for k, v in sorted(self.outcomes.items()))
                self.progress.update(self.task, advance=1 if result.good else 0, outcomes=text)
            case Notice(text=text, level="warning" | "error" as level):
                self.progress.console.print(f"[yellow]{level}:[/] {escape(text)}")


def summary_table(results: list[TrialResult]) -> Table:
    """One row per attempt and a totals caption: what the session recorded."""
    # a light box and short headers: an 80-column terminal shows every outcome whole
    table = Table(title="session summary", box=box.SIMPLE_HEAD)
    columns = ("trial", "status", "outcome", "qa", "slip", "s", "msgs")
    for col in (*columns, "drop", "gaps"):
        left = col in ("status", "outcome", "qa")
        table.add_column(col, justify="left" if left else "right", no_wrap=True)
    for r in results:
        stats = r.stats
        table.add_row(
            f"{r.index}" + (f" r{r.attempt}" if r.attempt > 1 else ""),  # a re-run's file
            r.status,
            r.result,
            r.qa or "-",
            "yes" if r.slipped else "",
            f"{r.duration_s:.2f}",
            str(sum(stats.messages.values())) if stats else "-",
            str(sum(stats.dropped.values())) if stats else "-",
            str(r.gaps),
        )
    counts = Counter(r.result for r in results)
    table.caption = "  ".join(f"{k}: {v}" for k, v in sorted(counts.items()))
    return table
