"""The `rig` command: the one place that wires every package together, lazily."""

import argparse
import sys
from pathlib import Path

from rich.console import Console

from rig.errors import RigError

EXIT_USAGE = 2


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    console = Console(highlight=False)
    if not hasattr(args, "handler"):
        parser.print_help()
        return EXIT_USAGE
    try:
        return args.handler(args, console) or 0
    except RigError as e:
        console.print(f"[bold red]error:[/] {e}", soft_wrap=True)
        return EXIT_USAGE


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rig", description="Run, record and inspect grasp trials.")
    sub = p.add_subparsers(title="commands", metavar="COMMAND")

    run = sub.add_parser(
        "run",
        help="run a protocol and record one MCAP file per trial",
        description="Run N trials of a protocol; each run makes a new session "
        "folder under --out and never overwrites anything.",
    )
    run.add_argument("--protocol", required=True, help="slip or pick (see `rig protocols`)")
    run.add_argument("--n", type=int, required=True, help="number of trials")
    run.add_argument("--rig", type=Path, help="rig file (default: the built-in simulated rig)")
    run.add_argument(
        "--sim",
        action="store_true",
        help="simulate every device (with --rig: that rig's motion and limits)",
    )
    run.add_argument("--seed", type=int, help="session seed (default: drawn and recorded)")
    run.add_argument(
        "--out",
        type=Path,
        default=Path("sessions"),
        help="folder that holds session folders (default: sessions/)",
    )
    run.add_argument(
        "--dry-run",
        action="store_true",
        help="print each trial's pull, duration and peaks; move and record nothing",
    )
    run.add_argument(
        "--realtime", action="store_true", help="pace the simulated rig to the wall clock"
    )
    run.set_defaults(handler=_run)

    protocols = sub.add_parser("protocols", help="list the protocols")
    protocols.set_defaults(handler=_protocols)

    inspect = sub.add_parser("inspect", help="rates, gaps, drops and outcomes of a session")
    inspect.add_argument("session", type=Path)
    inspect.set_defaults(handler=_inspect)

    check = sub.add_parser(
        "check",
        help="preflight: connect to every device and report",
        description="Connect to every device of the rig file, print one row "
        "each, exit non-zero if any failed.",
    )
    check.add_argument("--rig", type=Path, help="rig file (default: the built-in simulated rig)")
    check.set_defaults(handler=_check)

    recover = sub.add_parser("recover", help="rebuild readable files from crashed .partial trials")
    recover.add_argument("session", type=Path)
    recover.set_defaults(handler=_recover)
    return p


def _run(args, console: Console) -> int:
    from rig.commands.run import run_command

    return run_command(args, console)


def _protocols(args, console: Console) -> int:
    from protocols import PROTOCOLS

    for spec in PROTOCOLS.values():
        console.print(f"[bold]{spec.name:<6}[/] {spec.summary}")
    return 0


def _inspect(args, console: Console) -> int:
    from rig.commands.inspect import inspect_command

    return inspect_command(args.session, console)


def _check(args, console: Console) -> int:
    from rig.commands.check import check_command

    return check_command(args, console)


def _recover(args, console: Console) -> int:
    from rig.commands.recover import recover_command

    return recover_command(args.session, console)


if __name__ == "__main__":
    sys.exit(main())
