"""The Futek load cell between gripper and arm: the force the arm pulls with, in N."""

from rig.features import Feature
from rig.samples import ForceReading
from rig.sim.physics.world import SimWorld
from rig.sim.twins.stream import SimStream

GRIPPER_MASS_KG = 0.35


class SimLoadCell(SimStream):
    """What the fingers carry plus the gripper's own inertia, with noise; tension positive."""

    topic = "/loadcell"
    message_type = ForceReading
    name = "simulated load cell"
    features = (Feature("force_n", "float32", (), "N", "pulling force, tension positive"),)

    def __init__(self, world: SimWorld, rate_hz: float = 150.0, noise_n: float = 0.02) -> None:
        super().__init__(world, rate_hz)
        self.noise_n = noise_n
        self._offset_n = 0.0

    def tare(self) -> None:
        self._offset_n = 0.0  # the simulated cell has no drift to remove

    def measure(self, t_ns: int) -> ForceReading:
        w = self.world
        carried = w.grasp.friction_n if w.grasp is not None else 0.0
        # pulling in −X: accelerating the gripper backwards stretches the cell
        if w.realistic:  # the rigid motion and the arm's vibration both
            inertia = -GRIPPER_MASS_KG * (w.accel[0] / 1000.0 + w.hand.vibration[0])
        else:
            inertia = -GRIPPER_MASS_KG * float(w.gripper_accel[0]) / 1000.0
        force = carried + inertia + float(w.noise.normal(0.0, self.noise_n)) - self._offset_n
        return ForceReading(force_n=round(force, 5))
