"""Where frames went missing, and when the board restarted, from `seq` and `t_us`."""

from typing import Literal

from rig.board.protocol import SampleFrame
from rig.board.stats import BoardStats

Verdict = Literal["next", "repeat", "reset"]


class SequenceTracker:
    """Counts gaps in `seq` into `stats`; a backward jump of `seq` or `t_us` is a reset.

    `t_us` catches the reset that `seq` alone would miss: one that lands just past the
    last `seq` before its 16-bit wrap.
    """

    def __init__(self, stats: BoardStats) -> None:
        self.stats = stats
        self.restart()

    def restart(self) -> None:
        """Take the next frame as the first (after opening the port or a reset)."""
        self._seq: int | None = None
        self._t_us = 0

    def verdict(self, frame: SampleFrame) -> Verdict:
        """Account for `frame`: the next one (after any gap), a repeat, or a board reset."""
        last = self._seq
        if last is not None:
            step = (frame.seq - last) & 0xFFFF
            backwards = (frame.t_us - self._t_us) % (1 << 32) >= 1 << 31
            if step == 0 and not backwards:
                return "repeat"
            if step >= 0x8000 or backwards:
                self._seq, self._t_us = frame.seq, frame.t_us
                return "reset"
            if step > 1:
                self.stats.seq_gaps += 1
                self.stats.frames_lost += step - 1
        self._seq, self._t_us = frame.seq, frame.t_us
        return "next"
