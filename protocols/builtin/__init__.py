"""The suite's own protocols, registered through the `rig.protocols` entry points like any lab's."""

from protocols.builtin.pulls import PICK, SLIP, pull_trial

__all__ = ["PICK", "SLIP", "pull_trial"]
