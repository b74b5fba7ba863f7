"""The suite's own protocols, registered through the `rig.protocols` entry points like any lab's."""

from protocols.builtin.pulls import MIXED, PICK, SLIP, pull_trial

__all__ = ["MIXED", "PICK", "SLIP", "pull_trial"]
