"""What a package's `rig` subcommands are made of, and options generated from config types.

Each package owns its commands: a `Command` joins a parser (the arguments) and its
handler, and the package lists them in its `commands` module; the `rig` console script
(`rig_suite`) only gathers them. A handler imports its heavy modules itself, so that
building the parser, `--help` and a bad argument cost no more than argparse.

Options that set a config are generated from the config's dataclass fields: the name
(`--max-samples` for `max_samples`, unless renamed), the type and the default shown in
the help all come from the field, so no default is written twice; the command gives the
help text. An option left out keeps the config's own default.
"""

import argparse
import dataclasses
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from rich.console import Console

Handler = Callable[[argparse.Namespace, Console], int]


@dataclass(frozen=True)
class Command:
    """One `rig` subcommand.

    Attributes:
        name: the subcommand (`rig NAME`).
        help: one line for `rig --help`.
        arguments: adds the subcommand's arguments to its parser (and may set its
            description, usage or sub-actions).
        run: the handler; it returns the exit code.
        description: the paragraph at the top of `rig NAME --help`.
        usage: argparse's usage line, where the generated one misleads.
    """

    name: str
    help: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Handler
    description: str = ""
    usage: str | None = None

    def install(
        # any parser's subcommands (the rig command's parser is an ArgumentParser subclass)
        self, commands: "argparse._SubParsersAction[Any]", chosen: bool
    ) -> None:
        """Add this command to the `rig` parser; only the `chosen` one builds its arguments.

        The others need only their name and help line (for `rig --help`), and building
        a command's arguments may import the config types its options come from.
        """
        parser = commands.add_parser(
            self.name, help=self.help, description=self.description or self.help, usage=self.usage
        )
        if chosen:
            parser.add_argument(
                "-v",
                "--verbose",
                action="store_true",
                default=argparse.SUPPRESS,
                help="show the log (the drivers' too); also `rig -v COMMAND`",
            )
            self.arguments(parser)
            parser.set_defaults(handler=self.run)


Group = argparse.ArgumentParser | argparse._ArgumentGroup


def add_config_options(
    group: Group,
    configs: Mapping[str, type],
    help: Mapping[str, str],
    names: Mapping[str, str] | None = None,
) -> None:
    """Add one option per field named in `help`, from the dataclasses in `configs`.

    `configs` maps a label to a config type; `help` maps field names to their help (a
    field it does not name gets no option); `names` renames options (`n_estimators` →
    `trees`). A field that several configs share (`seed`, `filter`) becomes one option
    whose help names each config's default.
    """
    names = names or {}
    seen: dict[str, list[tuple[str, dataclasses.Field[Any]]]] = {}
    for label, config in configs.items():
        for f in dataclasses.fields(config):
            if f.name in help and f.init:
                seen.setdefault(_option(f, names), []).append((label, f))
    for option, owners in seen.items():
        first = owners[0][1]
        defaults = {label: _default(f) for label, f in owners}
        shown = set(map(repr, defaults.values()))
        default = (
            _show(next(iter(defaults.values())))
            if len(shown) == 1
            else ", ".join(f"{label} {_show(v)}" for label, v in defaults.items())
        )
        kind = _parser_type(first)
        group.add_argument(
            f"--{option}",
            dest=option.replace("-", "_"),
            type=kind,
            default=None,
            metavar="N" if kind is int else "V",
            help=f"{help[first.name]} ({default})",
        )


def config_from_options(
    args: argparse.Namespace, config: Any, names: Mapping[str, str] | None = None
) -> Any:
    """`config` with every field whose option was given on the command line replaced."""
    given = {}
    for f in dataclasses.fields(config):
        value = getattr(args, _option(f, names or {}).replace("-", "_"), None)
        if value is not None and f.init:
            given[f.name] = value
    return dataclasses.replace(config, **given) if given else config


def _option(f: dataclasses.Field[Any], names: Mapping[str, str]) -> str:
    return names.get(f.name, f.name.replace("_", "-"))


def _default(f: dataclasses.Field[Any]) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def _show(value: Any) -> str:
    return "none" if value is None else f"{value:g}" if isinstance(value, float) else str(value)


def _parser_type(f: dataclasses.Field[Any]) -> Callable[[str], Any]:
    """int, float or str from the field's annotation (`float | None` reads as float)."""
    kind = f.type
    if isinstance(kind, types.UnionType) or typing.get_origin(kind) is typing.Union:
        kinds = [k for k in typing.get_args(kind) if k is not type(None)]
        kind = kinds[0] if len(kinds) == 1 else str
    if kind in (int, float, str):
        return kind
    return str
