"""Faults of the load-cell backends: each class has its own code (neither backend has vendor
codes) and what to do about it."""

from rig.errors import DeviceFault


class LoadCellError(DeviceFault):
    """The load cell could not be opened, read, or tared."""


class LoadCellOpenFailed(LoadCellError):
    """The amplifier's serial port cannot be opened."""

    code = 1
    hint = "Is the amplifier plugged in (`ls /dev/serial/by-id`) and the port free?"


class LoadCellNoCounts(LoadCellError):
    """The sensor board's frames carry no bridge-ADC count: its firmware has no ADC."""

    code = 2
    hint = (
        "Flash the board firmware built with the bridge ADC and check its wiring, "
        'or set [loadcell] kind = "serial_amplifier" in the rig file'
    )


class LoadCellStalled(LoadCellError):
    """No valid reading arrived for longer than the stall timeout."""

    code = 3
    hint = (
        "Is the amplifier streaming continuously at the rig file's baud rate? Check its "
        "output mode, then resume the session"
    )


class LoadCellDisconnected(LoadCellError):
    """The serial port went away: the amplifier was unplugged or powered off."""

    code = 4
    hint = "Is the amplifier still plugged in and powered? Plug it back in, then resume the session"


class LoadCellTareTimeout(LoadCellError):
    """Too few readings came to tare in time."""

    code = 5
    hint = "Is the load cell streaming? `rig check` shows its rate"


class LoadCellSubscriberFailed(LoadCellError):
    """Something fed with the readings raised: the load cell stopped publishing."""

    code = 6
    hint = "This is a bug in what records or shows the force: report it with the traceback"


class LoadCellNotStreaming(LoadCellError):
    """The board the load cell is digitised on is not connected."""

    code = 7
    hint = "Connect the board before the load cell (the rig connects them in that order)"
