"""`rig inspect SESSION`: per trial, what was recorded and how well."""

from pathlib import Path

from rich.console import Console
from rich.table import Table

from acquisition import open_session, open_trial
from acquisition.reader import topic_timing


def inspect_command(path: Path, console: Console) -> int:
    session = open_session(path)
    record = session.record
    console.print(
        f"[bold]{session.path}[/]  protocol {record['protocol']}  seed {record['seed']}"
        f"  {record['n']} trials planned  rig: {record['rig_source']}"
    )
    files = session.trial_files()
    for file in files:
        console.print(_trial_table(file))
    partials = sorted(session.path.glob("trial-*.mcap.partial"))
    for partial in partials:
        recovered = partial.with_name(partial.name.replace(".mcap.partial", ".recovered.mcap"))
        state = f"recovered as {recovered.name}" if recovered.exists() else "run `rig recover`"
        console.print(f"[yellow]{partial.name}[/]: crashed mid-trial, kept untouched; {state}")
    if not files and not partials:
        console.print("no trials recorded yet")
    return 0


def _trial_table(file: Path) -> Table:
    trial = open_trial(file)
    outcome = trial.metadata.get("outcome", {})
    timing = topic_timing(file)
    title = (
        f"{file.name}: {outcome.get('status', '?')}, outcome {outcome.get('result', '?')}"
        f"{' after slip' if outcome.get('slipped') == 'true' else ''}, "
        f"{float(outcome.get('duration_s', 'nan')):.2f} s, "
        f"sequence gaps {outcome.get('sequence_gaps', '?')}"
    )
    table = Table(title=title, title_justify="left")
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
