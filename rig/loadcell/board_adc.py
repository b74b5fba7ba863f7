"""The load cell digitised on the sensor board by a 24-bit bridge ADC (ADS1220 or NAU7802).

The board sends the bridge count in the same frame as its other channels, so force
shares the frame's `seq` and `t_us`: each ForceReading keeps the board sample's own log
and publish times, which is the point of digitising it there.
"""

from collections.abc import Callable
from typing import Any

from rig.errors import NotConnectedError
from rig.features import Feature
from rig.loadcell.errors import (
    NO_COUNTS,
    NOT_STREAMING,
    SUBSCRIBER_FAILED,
    TARE_TIMEOUT,
    LoadCellError,
)
from rig.loadcell.tare import TareWindow
from rig.publisher import Publisher
from rig.samples import BoardReading, ForceReading, Sample

FEATURES = (Feature("force_n", "float32", (), "N", "pulling force, tension positive"),)
# board frames in a row without a count before the firmware is declared ADC-less (≈0.1 s)
MISSING_SECONDS = 0.1


class BoardAdcLoadCell:
    """Republishes the board's `loadcell_counts` on `/loadcell` as newtons.

    Args:
        board: the sensor board stream (connected first) whose BoardReading samples carry
            `loadcell_counts`.
        newtons_per_count: calibration from the rig file; its sign makes tension positive.
        tare_counts: the count at zero force, from the rig file until `tare()` measures it.
        tare_samples: how many of the next board frames `tare()` averages.
    """

    topic = "/loadcell"
    message_type = ForceReading
    features = FEATURES

    def __init__(
        self,
        board,
        newtons_per_count: float,
        tare_counts: float = 0,
        *,
        tare_samples: int = 150,
    ) -> None:
        self.board = board
        self.newtons_per_count = newtons_per_count
        self.tare_samples = tare_samples
        self.name = "load cell on the sensor board"
        self.rate_hz = float(getattr(board, "rate_hz", 150.0))
        self._zero = float(tare_counts)
        self._publisher = Publisher()
        self._tare = TareWindow()
        self._unsubscribe: Callable[[], None] | None = None
        self._fault: BaseException | None = None
        self._missing_limit = max(1, round(MISSING_SECONDS * self.rate_hz))
        self._missing_run = 0
        self.readings = 0
        self.missing = 0  # board frames that came without a count

    # --- lifecycle -------------------------------------------------------------------

    def connect(self) -> None:
        """Listen to the board, which must already be connected."""
        if self._unsubscribe is not None:
            return
        try:
            self._unsubscribe = self.board.subscribe(self._on_board)
        except NotConnectedError as e:
            raise LoadCellError(
                self.name,
                NOT_STREAMING,
                "the sensor board is not connected",
                "Connect the board before the load cell (the rig connects them in that order)",
            ) from e
        self._fault = None
        self._missing_run = 0

    def close(self) -> None:
        if self._unsubscribe is not None:
            self._unsubscribe()
            self._unsubscribe = None
        self._publisher.clear()

    def __enter__(self) -> "BoardAdcLoadCell":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- what callers use ------------------------------------------------------------

    def subscribe(self, callback: Callable[[Any], None]) -> Callable[[], None]:
        """Receive every reading, on the board's reader thread; keep the callback short."""
        if self._unsubscribe is None:
            raise NotConnectedError(self.name)
        self.check()
        return self._publisher.subscribe(callback)

    def check(self) -> None:
        """Raise the fault the board's thread stored here, if any."""
        if self._fault is not None:
            raise self._fault

    @property
    def tare_counts(self) -> float:
        return self._zero

    @property
    def taring(self) -> bool:
        return self._tare.active

    def tare(self, samples: int | None = None, timeout_s: float | None = None) -> None:
        """Make the mean count of the next board frames the zero; block until it is set."""
        if self._unsubscribe is None:
            raise NotConnectedError(self.name)
        self.check()
        n = samples or self.tare_samples
        timeout = timeout_s if timeout_s is not None else 1.0 + 2 * n / self.rate_hz
        mean, got = self._tare.collect(n, timeout)
        self.check()
        if mean is None:
            raise LoadCellError(
                self.name,
                TARE_TIMEOUT,
                f"tare got {got} of {n} readings in {timeout:.1f} s",
                "Is the sensor board streaming? `rig check` shows its rate",
            )
        self._zero = mean

    def counts_to_newtons(self, counts: float) -> float:
        return (counts - self._zero) * self.newtons_per_count

    def describe(self) -> str:
        return (
            f"bridge ADC on the sensor board: {self.newtons_per_count:g} N/count, zero at "
            f"{self._zero:.1f} counts; {self.readings} readings, {self.missing} frames without"
        )

    # --- the board's reader thread ---------------------------------------------------

    def _on_board(self, sample: Sample) -> None:
        # runs on the board's thread: store faults, never raise into its reader
        payload = sample.payload
        if self._fault is not None or not isinstance(payload, BoardReading):
            return
        counts = payload.loadcell_counts
        if counts is None:
            self.missing += 1
            self._missing_run += 1
            if self._missing_run >= self._missing_limit:
                self._fault = LoadCellError(
                    self.name,
                    NO_COUNTS,
                    f"{self._missing_run} board frames in a row carry no load-cell count",
                    "Flash the board firmware built with the bridge ADC and check its wiring, "
                    'or set [loadcell] kind = "serial_amplifier" in the rig file',
                )
            return
        self._missing_run = 0
        self._tare.offer(counts)
        reading = ForceReading(force_n=self.counts_to_newtons(counts))
        try:
            self._publisher.publish(
                Sample(self.topic, sample.log_time_ns, sample.publish_time_ns, reading)
            )
        except Exception as e:  # noqa: BLE001 - stored, re-raised by check()
            self._fault = LoadCellError(
                self.name,
                SUBSCRIBER_FAILED,
                f"a subscriber of {self.topic} raised {e!r}; the load cell stopped",
                "Fix that subscriber, then close() and connect() again",
            )
            self._fault.__cause__ = e
            return
        self.readings += 1
