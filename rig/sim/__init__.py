"""The simulated rig, in three kinds.

- `physics`: one seeded `SimWorld` that couples every simulated device;
- `twins`: in-process devices that sample the world the way the real ones would;
- `wire`: simulators that the real drivers talk to over their real transports.
"""

from rig.sim.physics.operator import SimOperator
from rig.sim.physics.specimen import Specimen, draw_specimens
from rig.sim.physics.world import SimWorld

__all__ = ["SimOperator", "SimWorld", "Specimen", "draw_specimens"]
