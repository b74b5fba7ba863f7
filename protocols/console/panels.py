"""What the console's panels show, as rich renderables built from plain values."""

from collections import Counter

from rich.table import Table
from rich.text import Text

from protocols.updates import TrialStarted

PHASE_STYLE = {
    "pulling": "bold black on yellow",
    "stopped": "bold white on red",
    "paused": "bold black on cyan",
    "qa_review": "bold white on red",
    "seating": "bold black on green",
}


def trial_panel(trial: TrialStarted | None, phase: str, total: int, done: int) -> Table:
    """Trial k/N, the attempt, the phase and the trial's drawn parameters."""
    table = Table.grid(padding=(0, 1))
    table.add_column(style="dim", no_wrap=True)
    table.add_column(no_wrap=True)
    if trial is None:
        table.add_row("trial", f"- / {total}   ({done} done)")
    else:
        attempt = f"  attempt {trial.attempt}" if trial.attempt > 1 else ""
        table.add_row("trial", f"[bold]{trial.trial}[/] / {total}{attempt}   ({done} done)")
    table.add_row("phase", Text(f" {phase} ", style=PHASE_STYLE.get(phase, "bold")))
    if trial is not None:
        p = trial.pull
        table.add_row("pull", f"dx {p['dx_mm']:g}  dy {p['dy_mm']:.1f}  dz {p['dz_mm']:.1f} mm")
        table.add_row(
            "speed",
            f"{p['speed_mm_s']:.2f} mm/s  accel {p['acceleration_mm_s2']:g} mm/s²"
            f"  {trial.duration_s:.1f} s",
        )
        table.add_row("tomato", Text(trial.specimen_id or "(none declared: t)"))
        table.add_row("file", Text(trial.file))
    return table


def streams_table(
    rates: dict[str, float], nominal: dict[str, float], dropped: dict[str, int]
) -> Table:
    """Per stream: achieved rate against nominal, and the recorder's drops."""
    table = Table(box=None, padding=(0, 1), header_style="bold dim")
    for col, justify in (("stream", "left"), ("Hz", "right"), ("nominal", "right")):
        table.add_column(col, justify=justify, no_wrap=True)
    table.add_column("dropped", justify="right", no_wrap=True)
    for topic, want in nominal.items():
        rate = rates.get(topic, 0.0)
        style = "red" if rate < 0.9 * want else ""
        drops = dropped.get(topic, 0)
        table.add_row(
            topic,
            Text(f"{rate:.1f}", style=style),
            f"{want:g}",
            Text(str(drops), style="red" if drops else ""),
        )
    return table


def session_panel(
    outcomes: Counter, qa_fail: int, free_bytes: int | None, redraw_hz: float, message: str
) -> Table:
    """Outcome counts so far, disk space, how often the screen is redrawn."""
    table = Table.grid(padding=(0, 1))
    table.add_column(style="dim", no_wrap=True)
    table.add_column()
    counts = "  ".join(f"{k} {v}" for k, v in sorted(outcomes.items())) or "none yet"
    table.add_row("outcomes", counts)
    table.add_row("qa fail", Text(str(qa_fail), style="red" if qa_fail else ""))
    disk = "?" if free_bytes is None else f"{free_bytes / 1e9:.1f} GB free"
    table.add_row("disk", disk)
    table.add_row("screen", f"{redraw_hz:.1f} redraws/s")
    table.add_row("last", Text(message))  # the runner's words: config keys in brackets
    return table


def trace_label(name: str, label: str, unit: str, values: list[float]) -> Text:
    """The name, the latest value and the range of one trace."""
    if not values:
        return Text(f"{label}\n  -", style="dim")
    low, high, now = min(values), max(values), values[-1]
    return Text.assemble(
        (f"{label}", "bold"),
        f" {unit}\n",
        (f"{now:9.2f}", "bold cyan"),
        (f"\n{low:.1f} … {high:.1f}", "dim"),
    )


KEYS = (
    "[b]space[/]/[b]r[/] RELEASE   [b]s[/]/[b]Esc[/] STOP   [b]p[/] pause / go on   "
    "[b]m[/] mark   [b]t[/] new tomato   [b]Enter[/] seated   "
    "[b]a[/] re-run  [b]g[/] go on  [b]e[/] end (when asked)   [b]Ctrl-C[/] stop & quit"
)


STATE_STYLE = {
    "no_slip": "on green",
    "slip": "on yellow",
    "failed_grasp": "on red",
    "successful_pick": "on blue",
}
STATE_MARK = {"no_slip": "·", "slip": "S", "failed_grasp": "F", "successful_pick": "P"}


def grasp_strip(states: list[str], width: int, current=None, model: str = "") -> Text:
    """The live grasp state under the traces: one cell per stretch of the last seconds.

    `states` are the decisions, oldest first; each of the `width` cells shows the last
    decision of its stretch, coloured by state (and lettered, for a terminal without
    colour). `current` (a `protocols.live.Decision`) is written after the strip.
    """
    width = max(1, width)
    cells = []
    if states:
        n = len(states)
        for i in range(width):
            j = min(n - 1, ((i + 1) * n) // width - 1) if n >= width else None
            if n < width:  # fewer decisions than cells: right-aligned, one cell each
                k = i - (width - n)
                cells.append(states[k] if k >= 0 else None)
            else:
                cells.append(states[j])
    else:
        cells = [None] * width
    text = Text()
    for state in cells:
        if state is None:
            text.append(" ", style="dim")
        else:
            text.append(STATE_MARK.get(state, "?"), style=STATE_STYLE.get(state, "reverse"))
    if current is not None:
        text.append(
            f"  {current.state} p={current.probability:.2f} "
            f"({current.latency_ms:.2f} ms)",
            style="bold",
        )
    elif model:
        text.append(f"  {model}: no decision", style="dim")
    return text
