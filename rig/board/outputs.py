"""The gripper valve and the release magnet on the sensor board's digital outputs."""

from typing import Literal

from rig.board import protocol as wire
from rig.board.driver import ArduinoBoard
from rig.board.faults import BoardError
from rig.errors import ConfigError
from rig.outputs import OutputDevice

_BITS = {"valve": wire.OUTPUT_VALVE, "magnet": wire.OUTPUT_MAGNET}


class BoardOutput(OutputDevice):
    """One of the board's two outputs, as a `DigitalOutput`: idempotent engage / release.

    The board drives the pin; the driver repeats the command every 100 ms, and the
    firmware falls back to its safe state 500 ms after the host goes quiet.
    """

    def __init__(
        self,
        board: ArduinoBoard,
        which: Literal["valve", "magnet"],
        safe_state: Literal["engaged", "released"] | None = None,
    ) -> None:
        if which not in _BITS:
            raise ConfigError(f"board output {which!r}: use 'valve' or 'magnet'")
        super().__init__()
        self.board = board
        self.which = which
        self.safe_state = safe_state
        self.name = f"sensor board {which} output"
        self._bit = _BITS[which]

    def _open(self) -> None:
        """Connect the board if needed and check that its firmware drives this output."""
        if not self.board.connected:
            self.board.connect()
        hello = self.board.hello
        if hello is None:  # connect() raises when no HELLO comes, so this is a driver bug
            raise BoardError(
                f"the sensor board connected without a HELLO, so it cannot drive the {self.which}",
                "reconnect the board and retry",
            )
        if not hello.features & wire.FEATURE_OUTPUTS:
            raise BoardError(
                f"the firmware was built without outputs, so it cannot drive the {self.which}",
                "rebuild it with RIG_OUTPUTS=1 or move the output to the arm's GPIO",
            )
        firmware_safe = "engaged" if hello.safe_outputs & self._bit else "released"
        if self.safe_state is not None and self.safe_state != firmware_safe:
            raise ConfigError(
                f"outputs.{self.which}.safe_state is {self.safe_state!r} but the firmware's is "
                f"{firmware_safe!r}; change the rig file or rebuild with RIG_SAFE_OUTPUTS"
            )

    def describe(self) -> str:
        hello = self.board.hello
        if hello is None:
            return f"the sensor board's {self.which} output, board not connected"
        safe = "engaged" if hello.safe_outputs & self._bit else "released"
        return f"the sensor board's {self.which} output; the firmware's safe state: {safe}"

    @property
    def engaged(self) -> bool:
        return bool(self.board.outputs & self._bit)

    def _set(self, on: bool) -> None:
        self.board.set_output(self._bit, on)
