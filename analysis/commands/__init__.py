"""The `rig` subcommand of the classifiers and the paper's evaluation: `analyze`."""

from analysis.commands.analyze import ANALYZE

COMMANDS = (ANALYZE,)
