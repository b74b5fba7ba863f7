"""The gripper valve and the release magnet, as simulated digital outputs."""

from rig.errors import NotConnectedError
from rig.sim.physics.world import SimWorld


class SimValve:
    """Gripper valve: engaged = pressure on = fingers closed."""

    name = "simulated gripper valve"

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self._connected = False

    def connect(self) -> None:
        self._connected = True

    def close(self) -> None:
        self._connected = False

    def check(self) -> None:
        """A simulated output stores no faults: there is nothing to raise."""

    def stats(self) -> dict[str, int]:
        return {}

    def describe(self) -> str:
        return self.name

    def _require(self) -> None:
        if not self._connected:
            raise NotConnectedError(self.name)

    def engage(self) -> None:
        self._require()
        self.world.valve_on = True

    def release(self) -> None:
        self._require()
        self.world.valve_on = False

    @property
    def engaged(self) -> bool:
        return self.world.valve_on


class SimMagnet(SimValve):
    """Release magnet: engaged = string held; release() drops the string."""

    name = "simulated release magnet"

    def engage(self) -> None:
        self._require()
        self.world.set_magnet(True)

    def release(self) -> None:
        self._require()
        self.world.set_magnet(False)

    @property
    def engaged(self) -> bool:
        return self.world.magnet_on
