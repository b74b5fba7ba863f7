"""`/sim/truth` of the wire-level simulated world, on the real drivers' session clock.

The in-process simulated rig records the true grasp state beside the sensors; so must
the wire-level one, or its trials cannot say what happened (their outcome would be
`unlabelled`, as on the real rig) and its labels cannot be scored. The simulated board
publishes it as it samples the world for each frame, stamped with that frame's capture
time mapped onto the session clock of the rig that records it.
"""

from collections.abc import Callable

from rig.errors import NotConnectedError
from rig.publisher import Publisher
from rig.samples import Sample, SimTruth
from rig.sim.twins.truth import SimTruthStream, truth_of


class WireTruthStream:
    """The simulator's truth as a stream of the rig: connect, subscribe, close."""

    topic = SimTruthStream.topic
    message_type = SimTruth
    name = SimTruthStream.name
    features = SimTruthStream.features

    def __init__(self, rate_hz: float, to_session_ns: Callable[[int], int]) -> None:
        self.rate_hz = rate_hz
        self._to_session_ns = to_session_ns
        self._publisher: Publisher[Sample] = Publisher()
        self._connected = False

    def connect(self) -> None:
        self._connected = True

    def close(self) -> None:
        self._connected = False

    def check(self) -> None:
        """Nothing to raise: the truth is read from the world, not from a wire."""

    def stats(self) -> dict[str, int]:
        return {}

    def describe(self) -> str:
        return f"{self.name} at {self.rate_hz:g} Hz (wire-level simulated world)"

    def subscribe(self, callback) -> Callable[[], None]:
        if not self._connected:
            raise NotConnectedError(self.name)
        return self._publisher.subscribe(callback)

    def sample(self, capture_monotonic_ns: int, world) -> None:
        """Publish the world's state as the board samples it (called with the world locked)."""
        if self._connected and self._publisher.has_subscribers:
            t = self._to_session_ns(capture_monotonic_ns)
            self._publisher.publish(Sample(self.topic, t, t, truth_of(world)))
