"""The gripper valve and the release magnet, as simulated digital outputs."""

from rig.errors import ConfigError, NotConnectedError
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


class SimPressureRegulator(SimValve):
    """The gripper's pressure regulator: its setting scales the valve's pressure in the
    simulated world (1.0: the working pressure, as a rig without a regulator has)."""

    name = "simulated pressure regulator"

    def __init__(self, world: SimWorld, max_fraction: float) -> None:
        super().__init__(world)
        self.max_fraction = max_fraction

    def set_fraction(self, fraction: float) -> None:
        self._require()
        if not 0.0 <= fraction <= self.max_fraction:
            raise ConfigError(
                f"the {self.name} goes from 0 to {self.max_fraction:g} of the working "
                f"pressure ([outputs.pressure] max_fraction), not {fraction:g}"
            )
        self.world.pressure_setting = fraction

    @property
    def fraction(self) -> float:
        return self.world.pressure_setting
