"""The `rig` console script: every package's subcommands under one parser.

A subcommand's handler returns its exit code; a `RigError` (every error the suite
raises on purpose: a bad option, a rig file with problems, a session that cannot be
resumed) becomes one line, `error: ...`, and exit code 2; so does a bad argument. An
`OSError` the command did not foresee (the disk filled, a permission changed while it
ran) is a fault at run time: one line naming the file, exit code 1.
"""

import argparse
import errno
import sys

from rich.console import Console
from rich.markup import escape

from acquisition.commands import COMMANDS as ACQUISITION_COMMANDS
from analysis.commands import COMMANDS as ANALYSIS_COMMANDS
from datasets.commands import COMMANDS as DATASETS_COMMANDS
from protocols.commands import COMMANDS as PROTOCOLS_COMMANDS
from protocols.commands.run import run_command
from rig.commandline import Command
from rig.commands import COMMANDS as RIG_COMMANDS
from rig.errors import OutputExistsError, RigError

EXIT_USAGE = 2
EXIT_FAULT = 1


def _load_classifier(folder):
    """`rig run --classifier MODEL`: analysis's online classifier, for protocols' runner."""
    from analysis.online import load_online

    return load_online(folder)


# in the order `rig --help` lists them: what a session goes through; `rig run` gets the
# classifier loader here, the one place that may join protocols and analysis
COMMANDS: tuple[Command, ...] = (
    *(run_command(_load_classifier) if c.name == "run" else c for c in PROTOCOLS_COMMANDS),
    *ACQUISITION_COMMANDS,
    *RIG_COMMANDS,
    *DATASETS_COMMANDS,
    *ANALYSIS_COMMANDS,
)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = parser_for(argv)
    try:
        args = parser.parse_args(argv)
    except UsageError as e:
        Console(highlight=False, stderr=True).print(str(e), markup=False, soft_wrap=True)
        return EXIT_USAGE
    console = Console(highlight=False)
    if not hasattr(args, "handler"):
        parser.print_help()
        return EXIT_USAGE
    from rig.logs import quiet, show_on

    quiet()
    if getattr(args, "verbose", False):
        show_on(console)
    try:
        return args.handler(args, console) or 0
    except OSError as e:
        console.print(f"[bold red]error:[/] {escape(_os_error(e))}", soft_wrap=True)
        return EXIT_FAULT
    except OutputExistsError as e:  # every command that makes a folder takes these two
        console.print(
            f"[bold red]error:[/] {escape(str(e))}: choose another --out, or pass --overwrite",
            soft_wrap=True,
        )
        return EXIT_USAGE
    except RigError as e:
        console.print(f"[bold red]error:[/] {escape(str(e))}", soft_wrap=True)
        return EXIT_USAGE


class UsageError(Exception):
    """A command line argparse refused, as one line."""


class _Parser(argparse.ArgumentParser):
    """argparse, but a bad argument is one line that says where the help is."""

    def error(self, message: str):  # type: ignore[override]
        raise UsageError(f"{self.prog}: error: {message} (see `{self.prog} --help`)")


def _os_error(e: OSError) -> str:
    where = f"{e.filename}: " if e.filename else ""
    what = e.strerror or str(e)
    hint = {
        errno.ENOSPC: "free some space and try again",
        errno.EDQUOT: "free some space and try again",
        errno.EACCES: "check the permissions of that file or folder",
        errno.EPERM: "check the permissions of that file or folder",
        errno.EROFS: "its file system is read-only: choose another place",
        errno.ENOENT: "check the path",
        errno.EADDRINUSE: "another program holds that address: stop it, or wait and try again",
    }.get(e.errno, "check the file or folder it names")
    return f"{where}{what}; {hint}"


def parser_for(argv: list[str]) -> argparse.ArgumentParser:
    """The `rig` parser, with the arguments of the subcommand `argv` names built."""
    parser = _Parser(prog="rig", description="Run, record, label and analyse grasp trials.")
    parser.add_argument(
        "-v", "--verbose", action="store_true", help="show the log (the drivers' too)"
    )
    commands = parser.add_subparsers(title="commands", metavar="COMMAND")
    chosen = next((a for a in argv if not a.startswith("-")), None)
    for command in COMMANDS:
        command.install(commands, chosen=command.name == chosen)
    return parser


if __name__ == "__main__":
    sys.exit(main())
