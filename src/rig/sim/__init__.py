"""The simulated rig: every device driven by one seeded `SimWorld`."""

from rig.sim.operator import SimOperator
from rig.sim.specimen import Specimen, draw_specimens
from rig.sim.world import SimWorld

__all__ = ["SimOperator", "SimWorld", "Specimen", "draw_specimens"]
