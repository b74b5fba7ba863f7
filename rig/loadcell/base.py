"""What both load-cell backends share: the stream they declare, and `tare()`."""

from rig.errors import NotConnectedError
from rig.features import Feature
from rig.loadcell.errors import LoadCellSubscriberFailed, LoadCellTareTimeout
from rig.loadcell.tare import TareWindow
from rig.samples import ForceReading
from rig.streaming import StreamingDevice

FEATURES = (Feature("force_n", "float32", (), "N", "pulling force, tension positive"),)


class TaredLoadCell(StreamingDevice):
    """`/loadcell` in newtons, zeroed by `tare()`.

    A backend keeps its zero in `_zero`, offers every valid raw reading to `_tare`, and
    says how many readings it counted in `stats()`.
    """

    topic = "/loadcell"
    message_type = ForceReading
    features = FEATURES
    subscriber_fault = LoadCellSubscriberFailed
    rate_hz: float

    def __init__(self, tare_samples: int, zero: float = 0.0) -> None:
        super().__init__()
        self.tare_samples = tare_samples
        self._zero = float(zero)
        self._tare = TareWindow()

    @property
    def taring(self) -> bool:
        return self._tare.active

    def tare(self, samples: int | None = None, timeout_s: float | None = None) -> None:
        """Make the mean of the next raw readings the zero; block until it is set."""
        if not self.connected:
            raise NotConnectedError(self.name)
        self.check()
        n = samples or self.tare_samples
        timeout = timeout_s if timeout_s is not None else 1.0 + 2 * n / self.rate_hz
        mean, got = self._tare.collect(n, timeout)
        self.check()
        if mean is None:
            raise LoadCellTareTimeout(
                self.name, f"tare got {got} of {n} readings in {timeout:.1f} s"
            )
        self._zero = mean
