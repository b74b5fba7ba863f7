"""What every simulated streaming device shares: the lifecycle of `rig.streaming`."""

from collections.abc import Callable

from rig.samples import Sample
from rig.sim.physics.world import SimWorld
from rig.streaming import StreamingDevice


class SimStream(StreamingDevice):
    """Publishes samples from the world to subscribers, at `rate_hz`, once connected.

    It has no thread of its own: the world calls it as simulated time passes, inside the
    `sleep_until` of whoever advances the clock, so what a subscriber raises reaches that
    caller directly. Samples are measured only while someone subscribes.
    """

    topic: str = ""
    message_type: type = object
    name: str = "simulated device"

    def __init__(self, world: SimWorld, rate_hz: float) -> None:
        super().__init__()
        self.world = world
        self.rate_hz = rate_hz
        self._registered = False

    def _open(self) -> None:
        if not self._registered:
            self.world.add_emitter(self.rate_hz, self._emit)
            self._registered = True

    def stats(self) -> dict[str, int]:
        """A simulated device counts nothing: its samples are never damaged or lost."""
        return {}

    def describe(self) -> str:
        return f"{self.name} at {self.rate_hz:g} Hz"

    # the realistic world's devices stamp samples as their real drivers would: a best
    # estimate of capture time and a later receive time (`rig.sim.twins.latency`)
    _stamps: Callable[[int], tuple[int, int]] | None = None

    def _emit(self, t_ns: int) -> None:
        if not (self._connected and self.has_subscribers):
            return
        log_ns, publish_ns = (t_ns, t_ns) if self._stamps is None else self._stamps(t_ns)
        self._publish(Sample(self.topic, log_ns, publish_ns, self.measure(t_ns)))

    def measure(self, t_ns: int):
        raise NotImplementedError
