"""The `rig` console script: every package's subcommands under one parser.

A subcommand's handler returns its exit code; a `RigError` (every error the suite
raises on purpose: a bad option, a rig file with problems, a session that cannot be
resumed) becomes one line, `error: ...`, and exit code 2.
"""

import argparse
import sys

from rich.console import Console
from rich.markup import escape

from acquisition.commands import COMMANDS as ACQUISITION_COMMANDS
from analysis.commands import COMMANDS as ANALYSIS_COMMANDS
from datasets.commands import COMMANDS as DATASETS_COMMANDS
from protocols.commands import COMMANDS as PROTOCOLS_COMMANDS
from rig.commandline import Command
from rig.commands import COMMANDS as RIG_COMMANDS
from rig.errors import OutputExistsError, RigError

EXIT_USAGE = 2
# in the order `rig --help` lists them: what a session goes through
COMMANDS: tuple[Command, ...] = (
    *PROTOCOLS_COMMANDS,
    *ACQUISITION_COMMANDS,
    *RIG_COMMANDS,
    *DATASETS_COMMANDS,
    *ANALYSIS_COMMANDS,
)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = parser_for(argv)
    args = parser.parse_args(argv)
    console = Console(highlight=False)
    if not hasattr(args, "handler"):
        parser.print_help()
        return EXIT_USAGE
    try:
        return args.handler(args, console) or 0
    except OutputExistsError as e:  # every command that makes a folder takes these two
        console.print(
            f"[bold red]error:[/] {escape(str(e))}: choose another --out, or pass --overwrite",
            soft_wrap=True,
        )
        return EXIT_USAGE
    except RigError as e:
        console.print(f"[bold red]error:[/] {escape(str(e))}", soft_wrap=True)
        return EXIT_USAGE


def parser_for(argv: list[str]) -> argparse.ArgumentParser:
    """The `rig` parser, with the arguments of the subcommand `argv` names built."""
    parser = argparse.ArgumentParser(
        prog="rig", description="Run, record, label and analyse grasp trials."
    )
    commands = parser.add_subparsers(title="commands", metavar="COMMAND")
    chosen = next((a for a in argv if not a.startswith("-")), None)
    for command in COMMANDS:
        command.install(commands, chosen=command.name == chosen)
    return parser


if __name__ == "__main__":
    sys.exit(main())
