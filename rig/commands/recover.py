"""`rig recover SESSION`: rebuild readable files from trials a crash left as .partial."""

from pathlib import Path

from rich.console import Console

from acquisition import open_session, recover_partial


def recover_command(path: Path, console: Console) -> int:
    session = open_session(path)
    partials = sorted(session.path.glob("trial-*.mcap.partial"))
    if not partials:
        console.print(f"nothing to recover in {session.path}: no .partial trial files")
        return 0
    for partial in partials:
        target = partial.with_name(partial.name.replace(".mcap.partial", ".recovered.mcap"))
        if target.exists():
            console.print(f"{partial.name}: already recovered as {target.name}")
            continue
        out, count = recover_partial(partial, target)
        session.journal.append(
            "trial_recovered", partial=partial.name, file=out.name, messages=count
        )
        console.print(
            f"{partial.name}: {count} messages recovered into {out.name}; "
            "the partial is kept as it was"
        )
    return 0
