"""The `rig` subcommands that read sessions back: `inspect` and `recover`."""

from acquisition.commands.inspect import INSPECT
from acquisition.commands.recover import RECOVER

COMMANDS = (INSPECT, RECOVER)
