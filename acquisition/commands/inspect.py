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
    """Print every trial's files and states; 0 when every trial has a good attempt, else 1."""
    from acquisition import open_session
    from acquisition.integrity import check_session

    session = open_session(path)
    record = session.record
    console.print(
        f"[bold]{escape(str(session.path))}[/]  protocol {escape(record.protocol)}  seed "
        f"{record.seed}  {record.n} trials planned  rig: {escape(record.rig_source)}",
        soft_wrap=True,
    )
    if not session.journal.path.exists():
        console.print(
            "[yellow]warning:[/] the session has no journal.jsonl: each file is checked by "
            "its own CRCs only, not against the sha256 recorded when it was finished",
            soft_wrap=True,
        )
    check = check_session(session)
    recorded = [t for t in check.trials if t.attempts]
    for trial in recorded:
        for a in trial.attempts:
            if a.state in _TABLED:
                console.print(_trial_table(a))
            else:
                console.print(_attempt_line(a, session.path), soft_wrap=True)
    good = [t.index for t in check.trials if t.good]
    never = [t.index for t in check.trials if not t.attempts]
    again = [t.index for t in check.trials if t.attempts and not t.good]
    console.print(
        f"{len(good)} of {record.n} trials complete and passed QA"
        + (f"; never started: {_numbers(never)}" if never else "")
        + (f"; to record again: {_numbers(again)}" if again else ""),
        soft_wrap=True,
    )
    if not recorded:
        console.print("no trials recorded yet")
    if check.all_good:
        return 0
    console.print(
        f"`rig run --resume {escape(str(session.path))}` records "
        f"{'it' if len(never) + len(again) == 1 else 'them'}; every file on disk is kept",
        soft_wrap=True,
    )
    return EXIT_INCOMPLETE


EXIT_INCOMPLETE = 1
# states whose file is shown as a table of its topics; the others get one line
_TABLED = ("good", "aborted", "failed-qa")


def _numbers(indices: list[int]) -> str:
    return ", ".join(map(str, indices))


def _attempt_line(a, session_path: Path) -> str:
    name = escape(a.path.name)
    if a.state == "superseded":
        status = a.check.outcome.get("status", "?")
        return f"[dim]{name}[/]: superseded ({escape(status)}), {escape(a.superseded_by)} stands"
    if a.state == "corrupt":
        after = f"; superseded by {escape(a.superseded_by)}" if a.superseded_by else ""
        how = "" if a.check.journal_sha256 else " (the journal has no sha256 for it)"
        return (
            f"[red]{name}[/]: corrupt, {escape(a.problem)}{how}; kept as it is, not used for "
            f"labels or datasets{after}"
        )
    recovered = a.recovered
    if a.attempt.state == "recovered":  # its partial is gone: only the copy is left
        return f"[yellow]{name}[/]: crashed mid-trial, recovered copy " + (
            "reads back" if recovered is None or recovered.intact else escape(recovered.problem)
        )
    if recovered is None:
        state = f"run `rig recover {escape(str(session_path))}`"
    elif recovered.intact:
        state = f"recovered as {escape(recovered.path.name)}"
    else:
        state = (
            f"its copy {escape(recovered.path.name)} {escape(recovered.problem)}: run `rig "
            f"recover {escape(str(session_path))}` to recover it again"
        )
    return f"[yellow]{name}[/]: crashed mid-trial, kept untouched; {state}"


def _trial_table(a) -> Table:
    from acquisition import open_trial
    from acquisition.reader import topic_timing

    file = a.path
    trial = open_trial(file)
    outcome = trial.metadata.get("outcome", {})
    meta = trial.metadata.get("trial", {})
    timing = topic_timing(file)
    qa = outcome.get("qa", "")
    title = (
        f"{file.name}: {a.state}; {outcome.get('status', '?')}, outcome "
        f"{outcome.get('result', '?')}"
        f"{' after slip' if outcome.get('slipped') == 'true' else ''}, "
        f"{float(outcome.get('duration_s', 'nan')):.2f} s, "
        f"sequence gaps {outcome.get('sequence_gaps', '?')}"
        + (f", QA {qa}" if qa else "")
        + (f" ({outcome['qa_reason']})" if outcome.get("qa_reason") else "")
        + (f", reason: {outcome['reason']}" if outcome.get("reason") else "")
        + (f", tomato {meta['specimen_id']}" if meta.get("specimen_id") else "")
        + (f", supersedes {meta['supersedes']}" if meta.get("supersedes") else "")
    )
    if a.check is not None and not a.check.journal_sha256:
        title += ", not in the journal: checked by its CRCs only"
    notes = outcome.get("notes", "[]")
    table = Table(title=escape(title), title_justify="left", caption_justify="left")
    if notes not in ("", "[]"):
        table.caption = escape(f"notes: {notes}")
    for col in ("topic", "messages", "rate Hz", "nominal Hz", "dropped"):
        table.add_column(col, justify="left" if col == "topic" else "right")
    for topic, count in sorted(trial.topics.items()):
        span = timing.get(topic)
        rate = (
            (count - 1) / ((span[1] - span[0]) / 1e9)
            if span is not None and count > 1 and span[1] > span[0]
            else None
        )
        nominal = trial.channel_metadata(topic).get("rate_hz", "")
        table.add_row(
            escape(topic),
            str(count),
            f"{rate:.2f}" if rate else "-",
            nominal,
            outcome.get(f"dropped{topic}", "?"),
        )
    return table


INSPECT = Command(
    name="inspect",
    help="rates, gaps, drops, outcomes and the state of every trial file of a session",
    description="Check every trial file of a session against the journal's sha256 and its "
    "own CRCs, and print each trial's files with their state (good, superseded, corrupt, "
    "crashed, aborted, failed-qa) and, for the standing ones, rates, gaps and drops per "
    "topic. Exits 0 when every planned trial has a good attempt, 1 otherwise.",
    arguments=_arguments,
    run=_inspect_command,
)
