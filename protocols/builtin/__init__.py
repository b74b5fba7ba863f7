"""The suite's own protocols, registered through the `rig.protocols` entry points like any lab's."""

from protocols.builtin.assist import PICK_ASSIST, assist_trial
from protocols.builtin.plant import PLANT, PLANT_MIXED, plant_trial
from protocols.builtin.pulls import MIXED, MIXED_GRIPS, PICK, SLIP, pull_trial

__all__ = [
    "MIXED",
    "MIXED_GRIPS",
    "PICK",
    "PICK_ASSIST",
    "PLANT",
    "PLANT_MIXED",
    "SLIP",
    "assist_trial",
    "plant_trial",
    "pull_trial",
]
