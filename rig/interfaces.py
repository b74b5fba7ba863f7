"""The devices of the rig, as small structural protocols: the whole contract the engine uses.

Real and simulated backends satisfy these without inheriting from them. The runner, the
health check, the quality gate, `rig check` and the console use a device only through
the members named here, so a new backend that has them works everywhere. Every
streaming device publishes timestamped samples (see `rig.samples`) to its subscribers;
the recorder is one subscriber, the console another.
"""

from collections.abc import Callable, Mapping
from typing import Protocol, runtime_checkable

from rig.features import Feature
from rig.samples import Sample
from trajectories import Pose, Trajectory

Unsubscribe = Callable[[], None]
Subscriber = Callable[[Sample], None]


@runtime_checkable
class Device(Protocol):
    """What every device has: a name, a lifecycle, its faults, counters and a description."""

    @property
    def name(self) -> str:
        """What an operator calls it, in messages: "Arduino sensor board", "xArm"."""
        ...

    def connect(self) -> None:
        """Open the device; a second call does nothing."""

    def close(self) -> None:
        """Release the device; safe to call twice and after a failed `connect()`."""

    def check(self) -> None:
        """Raise the fault a reader thread stored, if any; the runner calls it every tick."""

    def stats(self) -> Mapping[str, int]:
        """Counters since the device was made (never reset: a trial diffs them)."""
        ...

    def describe(self) -> str:
        """What was found (model, firmware, mode, what the reader has seen), for `rig check`."""
        ...


@runtime_checkable
class Clock(Protocol):
    """The one session clock: integer nanoseconds, and a way to wait on it."""

    @property
    def runs_by_itself(self) -> bool:
        """Whether time passes without `sleep_until`: the wall clock, a paced simulation.

        An unpaced simulated clock holds still until someone sleeps on it, so waiting for
        a person must not spin it.
        """
        ...

    def now_ns(self) -> int: ...

    def sleep_until(self, t_ns: int) -> None: ...


@runtime_checkable
class Stream(Device, Protocol):
    """A device that publishes samples: sensor board, load cell, camera, arm state."""

    @property
    def topic(self) -> str: ...

    @property
    def message_type(self) -> type:
        """The payload type of its samples (`rig.samples`)."""
        ...

    @property
    def features(self) -> tuple[Feature, ...]:
        """What it records, declared before it connects: MCAP fields and dataset columns."""
        ...

    @property
    def rate_hz(self) -> float:
        """The nominal rate: channel metadata, the quality gate and `rig check` compare to it."""
        ...

    def subscribe(self, callback: Subscriber) -> Unsubscribe:
        """Call `callback(sample)` on the publishing thread for every sample; keep it short."""
        ...


@runtime_checkable
class Arm(Stream, Protocol):
    """A Cartesian arm that follows checked trajectories and publishes /arm/state."""

    def move(self, trajectory: Trajectory) -> None:
        """Check `trajectory` against the workspace, then start following it; returns at once."""

    @property
    def is_moving(self) -> bool:
        """True until the motion ends; raises the fault that ended it."""
        ...

    def stop(self) -> None:
        """Stop now, from any thread; the current motion is abandoned."""

    def pose(self) -> Pose: ...

    def free_drive(self, on: bool) -> None:
        """Manual mode on (the operator moves the arm by hand) or off (ready to move)."""


@runtime_checkable
class DigitalOutput(Device, Protocol):
    """One digital output: the gripper valve or the release magnet. Idempotent commands."""

    def engage(self) -> None: ...

    def release(self) -> None: ...

    @property
    def engaged(self) -> bool: ...


class PressureRegulator(Device, Protocol):
    """An analogue output setting the gripper's supply pressure: `[outputs.pressure]`.

    The setting is a fraction of the rig's working pressure (1.0: as without a
    regulator); a rig file bounds it (`max_fraction`) and names its safe setting.
    """

    def set_fraction(self, fraction: float) -> None: ...

    @property
    def fraction(self) -> float: ...


@runtime_checkable
class SensorBoard(Stream, Protocol):
    """The Arduino: three IMUs, IR, tension and tactile at 150 Hz."""


@runtime_checkable
class LoadCell(Stream, Protocol):
    """The pulling force between gripper and arm, in newtons."""

    def tare(self) -> None: ...


@runtime_checkable
class Camera(Stream, Protocol):
    """The gripper camera; samples carry the camera's own JPEG bytes."""


@runtime_checkable
class SimulatedPerson(Protocol):
    """The simulated rig's stand-in for the person at the rig.

    It seats each tomato in the simulated world and, when asked to, presses release
    through `press_release` (the same command as the console's button).
    """

    press_release: Callable[[str], None]

    def seat(self, trial_index: int, on_magnet: bool) -> None: ...

    def unseat(self) -> None: ...
