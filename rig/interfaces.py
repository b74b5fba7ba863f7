"""The devices of the rig, as small structural protocols.

Real and simulated backends satisfy these without inheriting from them. Every streaming
device publishes timestamped samples (see `rig.samples`) to its subscribers; the
recorder is one subscriber, the console another.
"""

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

from rig.features import Feature
from trajectories import Pose, Trajectory

Unsubscribe = Callable[[], None]


@runtime_checkable
class Device(Protocol):
    """Lifecycle shared by every device: connect, close, and use as a context manager."""

    def connect(self) -> None: ...
    def close(self) -> None: ...


@runtime_checkable
class Clock(Protocol):
    """The one session clock: integer nanoseconds, and a way to wait on it."""

    def now_ns(self) -> int: ...
    def sleep_until(self, t_ns: int) -> None: ...


@runtime_checkable
class Arm(Protocol):
    """A Cartesian arm that follows checked trajectories."""

    def connect(self) -> None: ...
    def close(self) -> None: ...
    def move(self, trajectory: Trajectory) -> None:
        """Start following `trajectory` (already checked); returns at once."""

    @property
    def is_moving(self) -> bool: ...
    def stop(self) -> None:
        """Stop now, from any thread; the current motion is abandoned."""

    def pose(self) -> Pose: ...


@runtime_checkable
class DigitalOutput(Protocol):
    """One digital output: the gripper valve or the release magnet. Idempotent commands."""

    def connect(self) -> None: ...
    def close(self) -> None: ...
    def engage(self) -> None: ...
    def release(self) -> None: ...
    @property
    def engaged(self) -> bool: ...


@runtime_checkable
class Stream(Protocol):
    """A device that publishes samples: sensor board, load cell, camera, arm state."""

    topic: str
    features: tuple[Feature, ...]

    def connect(self) -> None: ...
    def close(self) -> None: ...
    def subscribe(self, callback: Callable[[Any], None]) -> Unsubscribe: ...


class SensorBoard(Stream, Protocol):
    """The Arduino: three IMUs, IR, tension and tactile at 150 Hz."""


class LoadCell(Stream, Protocol):
    """The pulling force between gripper and arm, in newtons."""

    def tare(self) -> None: ...


class Camera(Stream, Protocol):
    """The gripper camera; samples carry the camera's own JPEG bytes."""
