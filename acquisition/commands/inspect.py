"""`rig inspect SESSION`: per trial, what was recorded and how well, and what superseded what."""

import argparse
from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from rig.commandline import Command


def _arguments(inspect: argparse.ArgumentParser) -> None:
    inspect.add_argument("session", type=Path, help="a session folder")


def _inspect_command(args: argparse.Namespace, console: Console) -> int:
    return inspect_session(args.session, console)


def inspect_session(path: Path, console: Console) -> int:
    from acquisition import open_session, open_trial

    session = open_session(path)
    record = session.record
    console.print(
        f"[bold]{escape(str(session.path))}[/]  protocol {record.protocol}  seed {record.seed}"
        f"  {record.n} trials planned  rig: {escape(record.rig_source)}"
    )
    files = session.trial_files()
    for file in files:
        console.print(_trial_table(file))
    current = {file.name for file in files}
    for attempt in session.attempts():
        if attempt.state != "finished" or attempt.path.name in current:
            continue
        newer = next(
            a.path.name
            for a in reversed(session.attempts(attempt.index))
            if a.state == "finished" and a.path.name in current
        )
        status = open_trial(attempt.path).metadata.get("outcome", {}).get("status", "?")
        console.print(
            f"[dim]{attempt.path.name}[/]: {status}, superseded by {newer} (kept on disk)"
        )
    partials = session.partials()
    for partial in partials:
        recovered = partial.with_name(partial.name.replace(".mcap.partial", ".recovered.mcap"))
        state = f"recovered as {recovered.name}" if recovered.exists() else "run `rig recover`"
        console.print(f"[yellow]{partial.name}[/]: crashed mid-trial, kept untouched; {state}")
    missing = [i for i in range(1, record.n + 1) if not session.attempts(i)]
    good = [f for f in files if _good(f)]
    console.print(
        f"{len(good)} of {record.n} trials complete and passed QA"
        + (f"; never started: {', '.join(map(str, missing))}" if missing else "")
    )
    if not files and not partials:
        console.print("no trials recorded yet")
    return 0


def _good(file: Path) -> bool:
    from acquisition import open_trial

    outcome = open_trial(file).metadata.get("outcome", {})
    return outcome.get("status") == "complete" and outcome.get("qa") != "fail"


def _trial_table(file: Path) -> Table:
    from acquisition import open_trial
    from acquisition.reader import topic_timing

    trial = open_trial(file)
    outcome = trial.metadata.get("outcome", {})
    meta = trial.metadata.get("trial", {})
    timing = topic_timing(file)
    qa = outcome.get("qa", "")
    title = (
        f"{file.name}: {outcome.get('status', '?')}, outcome {outcome.get('result', '?')}"
        f"{' after slip' if outcome.get('slipped') == 'true' else ''}, "
        f"{float(outcome.get('duration_s', 'nan')):.2f} s, "
        f"sequence gaps {outcome.get('sequence_gaps', '?')}"
        + (f", QA {qa}" if qa else "")
        + (f" ({outcome['qa_reason']})" if outcome.get("qa_reason") else "")
        + (f", reason: {outcome['reason']}" if outcome.get("reason") else "")
        + (f", tomato {meta['specimen_id']}" if meta.get("specimen_id") else "")
        + (f", supersedes {meta['supersedes']}" if meta.get("supersedes") else "")
    )
    notes = outcome.get("notes", "[]")
    table = Table(title=title, title_justify="left", caption_justify="left")
    if notes not in ("", "[]"):
        table.caption = f"notes: {notes}"
    for col in ("topic", "messages", "rate Hz", "nominal Hz", "dropped"):
        table.add_column(col, justify="left" if col == "topic" else "right")
    for topic, count in sorted(trial.topics.items()):
        first, last = timing.get(topic, (None, None))
        rate = (count - 1) / ((last - first) / 1e9) if count > 1 and last > first else None
        nominal = trial.channel_metadata(topic).get("rate_hz", "")
        table.add_row(
            topic,
            str(count),
            f"{rate:.2f}" if rate else "-",
            nominal,
            outcome.get(f"dropped{topic}", "?"),
        )
    return table


INSPECT = Command(
    name="inspect",
    help="rates, gaps, drops and outcomes of a session",
    arguments=_arguments,
    run=_inspect_command,
)
