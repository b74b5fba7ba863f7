"""What can go wrong with the sensor board, each with what to do about it.

The codes are this driver's own (the firmware has no error codes of its own: it reports
counters in STATUS frames), so a journal can tell the faults apart without parsing text.
"""

from rig.errors import DeviceFault

DEVICE = "sensor board"


class BoardError(DeviceFault):
    """Root of the sensor board's faults."""

    def __init__(self, message: str, hint: str | None = None) -> None:
        super().__init__(DEVICE, message, hint)


class BoardNotFound(BoardError):
    """The port does not exist or cannot be opened."""

    code = 1
    hint = (
        "plug the board in, check [board] port in the rig file "
        "(ls -l /dev/serial/by-id/) and that you are in the dialout group"
    )


class BoardBusy(BoardError):
    """Another program holds the port."""

    code = 2
    hint = "close the other program (Arduino IDE serial monitor, another rig run) and retry"


class BoardNoHello(BoardError):
    """The port opened but the firmware never said HELLO."""

    code = 3
    hint = (
        "flash rig/board/firmware/rig_board onto the board, check the baud rate "
        "(500000) and that the port is the sensor board's"
    )


class BoardStalled(BoardError):
    """No valid frame for longer than the watchdog allows."""

    code = 4
    hint = (
        "the board stopped sending or only garbage arrives: check the USB cable and the "
        "I2C wiring, then call reconnect() (reopening the port resets the board)"
    )


class BoardUnplugged(BoardError):
    """The port went away under the reader (USB unplugged, board lost power)."""

    code = 5
    hint = "plug the board back in, then call reconnect(); the trial in progress is incomplete"


class BoardReset(BoardError):
    """The board restarted by itself: its outputs went to their safe state."""

    code = 6
    hint = (
        "a power dip or a crash restarted the board, so the valve and magnet fell to their "
        "safe state and the trial is invalid; check the supply, then call reconnect()"
    )


class BoardProtocolMismatch(BoardError):
    """The firmware speaks another version of the wire format."""

    code = 7
    hint = "flash the firmware from this checkout (scripts/check_firmware.sh builds it)"


class BoardReaderCrashed(BoardError):
    """The reader thread stopped on an unexpected exception (kept as the cause)."""

    code = 8
    hint = "this is a bug: the cause is chained below; report it with the traceback"
