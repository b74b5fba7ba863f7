"""The `rig` subcommands that run protocols: `run`, `study` and `protocols`."""

from protocols.commands.protocols import PROTOCOLS
from protocols.commands.run import RUN
from protocols.commands.study import STUDY

COMMANDS = (RUN, STUDY, PROTOCOLS)
