"""A rig's devices, connected together and closed into their safe states."""

from collections.abc import Callable
from dataclasses import dataclass

from rig.config import OutputConfig, RigConfig
from rig.errors import RigError
from rig.interfaces import (
    Arm,
    Camera,
    Clock,
    Device,
    DigitalOutput,
    LoadCell,
    PressureRegulator,
    SensorBoard,
    SimulatedPerson,
    Stream,
)


@dataclass
class Rig:
    """The devices of one rig, connected together and closed into their safe states.

    `extra_streams` are streams that are not devices of the rig (the simulator's
    `/sim/truth`); `person` is the simulated operator, on a simulated rig only.
    """

    config: RigConfig
    arm: Arm
    valve: DigitalOutput
    magnet: DigitalOutput
    board: SensorBoard
    loadcell: LoadCell
    camera: Camera
    clock: Clock
    extra_streams: tuple[Stream, ...] = ()
    person: SimulatedPerson | None = None
    pressure: PressureRegulator | None = None  # `[outputs.pressure]`, where the rig has one

    @property
    def simulated(self) -> bool:
        """Whether a simulated person stands in for the operator (in-process or wire-level)."""
        return self.person is not None

    @property
    def streams(self) -> tuple[Stream, ...]:
        """Everything that publishes samples, in the order the recorder makes channels."""
        return (self.board, self.loadcell, self.camera, self.arm, *self.extra_streams)

    def devices(self) -> dict[str, Device]:
        devices: dict[str, Device] = {
            "arm": self.arm,
            "valve": self.valve,
            "magnet": self.magnet,
            "board": self.board,
            "loadcell": self.loadcell,
            "camera": self.camera,
        }
        if self.pressure is not None:
            devices["pressure"] = self.pressure
        return devices

    def connect(self) -> None:
        """Connect every device; report every failure at once."""
        failures = []
        for name, device in self.devices().items():
            try:
                device.connect()
            except (RigError, OSError) as e:
                failures.append(f"{name}: {e}")
        for stream in self.extra_streams:
            stream.connect()
        if failures:
            self.safe_stop()
            raise RigError("could not connect:\n  " + "\n  ".join(failures))

    def check(self) -> None:
        """Raise the first fault any device or stream stored (each is checked once)."""
        seen: set[int] = set()
        for device in (*self.devices().values(), *self.extra_streams):
            if id(device) not in seen:
                seen.add(id(device))
                device.check()

    def counters(self) -> dict[str, int]:
        """Every device's counters, as `device.<name>.<counter>`."""
        return {
            f"device.{name}.{key}": value
            for name, device in self.devices().items()
            for key, value in device.stats().items()
        }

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
        regulator, pressure = self.pressure, outputs.pressure
        if regulator is not None and pressure is not None:
            steps.append(
                (
                    f"set the pressure regulator to {pressure.safe_fraction:g}",
                    lambda: regulator.set_fraction(pressure.safe_fraction),
                )
            )
        for what, action in steps:
            try:
                action()
            except Exception as e:  # noqa: BLE001 - keep going: the next step matters too
                problems.append(f"could not {what}: {e}")
        return problems

    def close(self) -> list[str]:
        problems = self.safe_stop()
        for device in [*self.devices().values(), *self.extra_streams]:
            try:
                device.close()
            except Exception as e:  # noqa: BLE001
                problems.append(f"closing the {device.name}: {e}")
        return problems

    def __enter__(self) -> "Rig":
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _safe(output: DigitalOutput, cfg: OutputConfig) -> Callable[[], None]:
    return output.engage if cfg.safe_state == "engaged" else output.release
