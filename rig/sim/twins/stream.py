"""What every simulated streaming device shares: subscribers and the connect lifecycle."""

from collections.abc import Callable
from typing import Any

from rig.errors import NotConnectedError
from rig.samples import Sample
from rig.sim.physics.world import SimWorld


class SimStream:
    """Publishes samples from the world to subscribers, at `rate_hz`, once connected."""

    topic: str = ""
    message_type: type = object
    name: str = "simulated device"

    def __init__(self, world: SimWorld, rate_hz: float) -> None:
        self.world = world
        self.rate_hz = rate_hz
        self._subscribers: list[Callable[[Sample], None]] = []
        self._connected = False
        self._registered = False

    def connect(self) -> None:
        if not self._registered:
            self.world.add_emitter(self.rate_hz, self._emit)
            self._registered = True
        self._connected = True

    def close(self) -> None:
        self._connected = False

    def __enter__(self):
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def check(self) -> None:
        """A simulated device stores no faults: there is nothing to raise."""

    def stats(self) -> dict[str, int]:
        return {}

    def describe(self) -> str:
        return f"{self.name} at {self.rate_hz:g} Hz"

    def subscribe(self, callback: Callable[[Any], None]) -> Callable[[], None]:
        if not self._connected:
            raise NotConnectedError(self.name)
        self._subscribers.append(callback)
        return lambda: self._subscribers.remove(callback) if callback in self._subscribers else None

    @property
    def has_subscribers(self) -> bool:
        return bool(self._subscribers)

    # the realistic world's devices stamp samples as their real drivers would: a best
    # estimate of capture time and a later receive time (`rig.sim.twins.latency`)
    _stamps = None

    def _publish(self, t_ns: int, payload) -> None:
        if self._stamps is None:
            sample = Sample(self.topic, t_ns, t_ns, payload)
        else:
            log_ns, publish_ns = self._stamps(t_ns)
            sample = Sample(self.topic, log_ns, publish_ns, payload)
        for callback in list(self._subscribers):
            callback(sample)

    def _emit(self, t_ns: int) -> None:
        if self._connected and self._subscribers:
            self._publish(t_ns, self.measure(t_ns))

    def measure(self, t_ns: int):
        raise NotImplementedError
