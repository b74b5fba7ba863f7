"""`rig protocols`: the installed protocols, where each comes from, and any that failed."""

import argparse

from rich.console import Console
from rich.markup import escape

from rig.commandline import Command


def _arguments(parser: argparse.ArgumentParser) -> None:
    """No arguments."""


def _list(args: argparse.Namespace, console: Console) -> int:
    from protocols.registry import load_registry

    registry = load_registry()
    for p in registry.protocols.values():
        console.print(f"[bold]{escape(f'{p.name:<6}')}[/] {escape(p.spec.summary)}")
        console.print(f"       [dim]{escape(f'{p.distribution} {p.version}, {p.entry_point}')}[/]")
    for problem in registry.problems:
        console.print(f"[yellow]warning:[/] {escape(problem)}", soft_wrap=True)
    if not registry.protocols:
        console.print("no protocols installed: is the suite installed (pip install -e .)?")
        return 1
    return 0


PROTOCOLS = Command(
    name="protocols",
    help="list the installed protocols",
    description="List every protocol registered under the `rig.protocols` entry points of "
    "the installed packages (the suite's own and a lab's), with its package and version.",
    arguments=_arguments,
    run=_list,
)
