"""The suite's own protocols, registered through the `rig.protocols` entry points like any lab's."""

from protocols.builtin.assist import PICK_ASSIST, assist_trial
from protocols.builtin.pulls import PICK, SLIP, pull_trial

__all__ = ["PICK", "PICK_ASSIST", "SLIP", "assist_trial", "pull_trial"]
