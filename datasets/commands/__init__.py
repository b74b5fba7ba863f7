"""The `rig` subcommands that make training data: `label` and `dataset`."""

from datasets.commands.dataset import DATASET
from datasets.commands.label import LABEL

COMMANDS = (LABEL, DATASET)
