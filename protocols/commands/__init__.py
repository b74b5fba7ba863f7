"""The `rig` subcommands that run protocols: `run` and `protocols`."""

from protocols.commands.protocols import PROTOCOLS
from protocols.commands.run import RUN

COMMANDS = (RUN, PROTOCOLS)
