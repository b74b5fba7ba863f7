"""A rig's devices, connected together and closed into their safe states."""

from dataclasses import dataclass, field

from rig.config import RigConfig
from rig.errors import RigError


@dataclass
class Rig:
    """The devices of one rig, connected together and closed into their safe states."""

    config: RigConfig
    arm: object
    valve: object
    magnet: object
    board: object
    loadcell: object
    camera: object
    clock: object
    streams: list = field(default_factory=list)  # everything that publishes samples
    operator: object | None = None  # the simulated operator, on the simulated rig
    world: object | None = None

    @property
    def simulated(self) -> bool:
        return self.world is not None

    def devices(self) -> dict[str, object]:
        return {
            "arm": self.arm,
            "valve": self.valve,
            "magnet": self.magnet,
            "board": self.board,
            "loadcell": self.loadcell,
            "camera": self.camera,
        }

    def connect(self) -> None:
        """Connect every device; report every failure at once."""
        failures = []
        for name, device in self.devices().items():
            try:
                device.connect()
            except (RigError, OSError) as e:
                failures.append(f"{name}: {e}")
        for stream in self.streams:
            if stream not in self.devices().values():
                stream.connect()
        if failures:
            self.safe_stop()
            raise RigError("could not connect:\n  " + "\n  ".join(failures))

    def safe_stop(self) -> list[str]:
        """Stop the arm and put both outputs in the states the rig file names.

        Every step is tried even if an earlier one fails; the failures are returned.
        """
        problems = []
        outputs = self.config.outputs
        steps = [
            ("stop the arm", self.arm.stop),
            (f"set the valve {outputs.valve.safe_state}", _safe(self.valve, outputs.valve)),
            (f"set the magnet {outputs.magnet.safe_state}", _safe(self.magnet, outputs.magnet)),
        ]
        for what, action in steps:
            try:
                action()
            except Exception as e:  # noqa: BLE001 - keep going: the next step matters too
                problems.append(f"could not {what}: {e}")
        return problems

    def close(self) -> list[str]:
        problems = self.safe_stop()
        for device in [*self.devices().values(), *self.streams]:
            try:
                device.close()
            except Exception as e:  # noqa: BLE001
                problems.append(f"closing {device}: {e}")
        return problems

    def __enter__(self) -> "Rig":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _safe(output, cfg):
    return output.engage if cfg.safe_state == "engaged" else output.release
