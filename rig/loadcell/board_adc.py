"""The load cell digitised on the sensor board by a 24-bit bridge ADC (ADS1220 or NAU7802).

The board sends the bridge count in the same frame as its other channels, so force
shares the frame's `seq` and `t_us`: each ForceReading keeps the board sample's own log
and publish times, which is the point of digitising it there.
"""

from collections.abc import Callable

from rig.errors import NotConnectedError
from rig.interfaces import SensorBoard
from rig.loadcell.base import TaredLoadCell
from rig.loadcell.errors import LoadCellNoCounts, LoadCellNotStreaming
from rig.samples import BoardReading, ForceReading, Sample

# board frames in a row without a count before the firmware is declared ADC-less (≈0.1 s)
MISSING_SECONDS = 0.1


class BoardAdcLoadCell(TaredLoadCell):
    """Republishes the board's `loadcell_counts` on `/loadcell` as newtons.

    It has no thread of its own: it runs on the board's reader thread, and a fault found
    there (no counts, a failing subscriber) is stored for `check()`, never raised into
    the board's reader.

    Args:
        board: the sensor board stream (connected first) whose BoardReading samples carry
            `loadcell_counts`.
        newtons_per_count: calibration from the rig file; its sign makes tension positive.
        tare_counts: the count at zero force, from the rig file until `tare()` measures it.
        tare_samples: how many of the next board frames `tare()` averages.
    """

    def __init__(
        self,
        board: SensorBoard,
        newtons_per_count: float,
        tare_counts: float = 0,
        *,
        tare_samples: int = 150,
    ) -> None:
        super().__init__(tare_samples, tare_counts)
        self.board = board
        self.newtons_per_count = newtons_per_count
        self.name = "load cell on the sensor board"
        self.rate_hz = float(board.rate_hz)
        self._unsubscribe: Callable[[], None] | None = None
        self._missing_limit = max(1, round(MISSING_SECONDS * self.rate_hz))
        self._missing_run = 0
        self.readings = 0
        self.missing = 0  # board frames that came without a count

    # --- lifecycle (see rig.streaming.StreamingDevice) -------------------------------

    def _open(self) -> None:
        """Listen to the board, which must already be connected."""
        try:
            self._unsubscribe = self.board.subscribe(self._on_board)
        except NotConnectedError as e:
            raise LoadCellNotStreaming(self.name, "the sensor board is not connected") from e
        self._missing_run = 0

    def _close(self) -> None:
        if self._unsubscribe is not None:
            self._unsubscribe()
            self._unsubscribe = None

    # --- what callers use ------------------------------------------------------------

    @property
    def tare_counts(self) -> float:
        return self._zero

    def counts_to_newtons(self, counts: float) -> float:
        return (counts - self._zero) * self.newtons_per_count

    def stats(self) -> dict[str, int]:
        """Readings published, and board frames that came without a count."""
        return {"readings": self.readings, "missing": self.missing}

    def describe(self) -> str:
        return (
            f"bridge ADC on the sensor board: {self.newtons_per_count:g} N/count, zero at "
            f"{self._zero:.1f} counts; {self.readings} readings, {self.missing} frames without"
        )

    # --- the board's reader thread ---------------------------------------------------

    def _on_board(self, sample: Sample) -> None:
        if self.fault is not None:
            return  # stopped: check() says why
        try:
            self._relay(sample)
        except Exception as e:  # noqa: BLE001 - stored, re-raised by check()
            self._fail(e)

    def _relay(self, sample: Sample) -> None:
        payload = sample.payload
        if not isinstance(payload, BoardReading):
            return
        counts = payload.loadcell_counts
        if counts is None:
            self.missing += 1
            self._missing_run += 1
            if self._missing_run >= self._missing_limit:
                raise LoadCellNoCounts(
                    self.name, f"{self._missing_run} board frames in a row carry no load-cell count"
                )
            return
        self._missing_run = 0
        self._tare.offer(counts)
        reading = ForceReading(force_n=self.counts_to_newtons(counts))
        self._publish(Sample(self.topic, sample.log_time_ns, sample.publish_time_ns, reading))
        self.readings += 1
