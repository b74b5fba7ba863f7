"""`rig recover SESSION`: rebuild readable files from trials a crash left as .partial."""

import argparse
from pathlib import Path

from rich.console import Console

from rig.commandline import Command


def _arguments(recover: argparse.ArgumentParser) -> None:
    recover.add_argument("session", type=Path, help="a session folder")


def _recover_command(args: argparse.Namespace, console: Console) -> int:
    from acquisition import open_session
    from acquisition.recovery import recover_trials

    with open_session(args.session).locked() as session:
        recovered = recover_trials(session)
    if not recovered:
        console.print(f"nothing to recover in {session.path}: no .partial trial files")
    for r in recovered:
        if r.earlier:
            console.print(f"{r.partial.name}: already recovered as {r.recovered.name}")
        else:
            console.print(
                f"{r.partial.name}: {r.messages} messages recovered into {r.recovered.name}; "
                "the partial is kept as it was"
            )
    return 0


RECOVER = Command(
    name="recover",
    help="rebuild readable files from crashed .partial trials",
    arguments=_arguments,
    run=_recover_command,
)
