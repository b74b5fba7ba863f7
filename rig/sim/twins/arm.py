"""A simulated arm that follows checked trajectories and reports its state at 100 Hz."""

from rig.errors import NotConnectedError
from rig.features import Feature
from rig.safety import MotionCheck
from rig.samples import ArmState
from rig.sim.physics.world import SimWorld
from rig.sim.twins.stream import SimStream
from trajectories import Pose, Trajectory


class SimArm(SimStream):
    """The xArm's behaviour at the level the runner sees: move, stop, pose."""

    topic = "/arm/state"
    message_type = ArmState
    name = "simulated arm"
    features = (
        Feature("pose", "float64", (6,), "mm|deg", "measured TCP pose x, y, z, roll, pitch, yaw"),
        Feature("commanded", "float64", (6,), "mm|deg", "commanded TCP pose"),
    )

    def __init__(self, world: SimWorld, check: MotionCheck, rate_hz: float = 100.0) -> None:
        super().__init__(world, rate_hz)
        self._check = check

    def move(self, trajectory: Trajectory) -> None:
        if not self._connected:
            raise NotConnectedError(self.name)
        self._check(trajectory)
        self.world.start_motion(trajectory)

    @property
    def is_moving(self) -> bool:
        return self.world.arm_moving

    def stop(self) -> None:
        self.world.stop_motion()

    def pose(self) -> Pose:
        return self.world.pose

    def free_drive(self, on: bool) -> None:
        """Nothing to release: the simulated operator seats the fruit at the gripper."""
        if on:
            self.world.stop_motion()

    def measure(self, t_ns: int) -> ArmState:
        w = self.world
        state = "moving" if w.arm_moving else ("stopped" if w.arm_stopped else "ready")
        return ArmState(
            pose=[round(v, 4) for v in w.pose.as_list()],
            commanded=[round(v, 4) for v in w.commanded.as_list()],
            state=state,
        )
