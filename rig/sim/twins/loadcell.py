"""The Futek load cell between gripper and arm: the force the arm pulls with, in N."""

from rig.features import Feature
from rig.samples import ForceReading
from rig.sim.physics.world import SimWorld
from rig.sim.twins.stream import SimStream

GRIPPER_MASS_KG = 0.35
NOISE_N = 0.02  # the rig file's `[loadcell] noise_n` default


def pulling_force_n(world: SimWorld) -> float:
    """What the cell between gripper and arm feels, before its noise: what the fingers
    carry plus the gripper's own inertia (pulling in −X, accelerating the gripper
    backwards stretches the cell). The in-process twin and the wire-level simulators'
    bridge both read it."""
    carried = world.grasp.friction_n if world.grasp is not None else 0.0
    if world.realistic:  # the rigid motion and the arm's vibration both
        return carried - GRIPPER_MASS_KG * (world.accel[0] / 1000.0 + world.hand.vibration[0])
    return carried - GRIPPER_MASS_KG * float(world.gripper_accel[0]) / 1000.0


class SimLoadCell(SimStream):
    """What the fingers carry plus the gripper's own inertia, with noise; tension positive."""

    topic = "/loadcell"
    message_type = ForceReading
    name = "simulated load cell"
    features = (Feature("force_n", "float32", (), "N", "pulling force, tension positive"),)

    def __init__(self, world: SimWorld, rate_hz: float = 150.0, noise_n: float = NOISE_N) -> None:
        super().__init__(world, rate_hz)
        self.noise_n = noise_n
        self._offset_n = 0.0

    def tare(self) -> None:
        self._offset_n = 0.0  # the simulated cell has no drift to remove

    def measure(self, t_ns: int) -> ForceReading:
        w = self.world
        noise = float(w.noise.normal(0.0, self.noise_n))
        return ForceReading(force_n=round(pulling_force_n(w) + noise - self._offset_n, 5))
