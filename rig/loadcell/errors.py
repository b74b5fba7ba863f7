"""Faults of the load-cell backends; each says what to do next."""

from rig.errors import DeviceError

# our own codes: neither backend has vendor error numbers
OPEN_FAILED = 1
NO_COUNTS = 2
STALLED = 3
DISCONNECTED = 4
TARE_TIMEOUT = 5
SUBSCRIBER_FAILED = 6
NOT_STREAMING = 7


class LoadCellError(DeviceError):
    """The load cell could not be opened, read, or tared."""


class LoadCellStalled(LoadCellError):
    """No valid reading arrived for longer than the stall timeout."""


class LoadCellDisconnected(LoadCellError):
    """The serial port went away: the amplifier was unplugged or powered off."""
