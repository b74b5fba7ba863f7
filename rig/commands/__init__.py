"""The `rig` subcommands of the rig itself: `check`, `calibrate` and `sim`."""

from rig.commands.calibrate import CALIBRATE
from rig.commands.check import CHECK
from rig.commands.sim import SIM

COMMANDS = (CHECK, CALIBRATE, SIM)
