"""Finding and opening the board's serial port, with back-off while it comes back."""

import errno
import os
import time

import serial
from serial.tools import list_ports

from rig.board.faults import BoardBusy, BoardNotFound

# Arduino Mega 2560 (R3 and older) and the arduino.org Mega
ARDUINO_MEGA_USB_IDS = ("2341:0042", "2341:0010", "2A03:0042")
READ_TIMEOUT_S = 0.01  # the reader wakes at least this often, so the watchdog is prompt
WRITE_TIMEOUT_S = 0.2
BACKOFF_FIRST_S = 0.05
BACKOFF_MAX_S = 1.0


def find_port(port: str | None, usb_ids: tuple[str, ...]) -> str | None:
    """The port path: `port` if it exists, else the first device with one of `usb_ids`."""
    if port and os.path.exists(port):
        return port
    for usb_id in usb_ids:
        for info in sorted(list_ports.grep(f"VID:PID={usb_id}"), key=lambda p: p.device):
            return info.device
    return None


def open_port(port: str | None, baud: int, usb_ids: tuple[str, ...] = ()) -> serial.Serial:
    """Open the board's port exclusively (this resets a Mega); BoardNotFound or BoardBusy."""
    path = find_port(port, usb_ids)
    where = port or f"a USB device {'/'.join(usb_ids)}"
    if path is None:
        raise BoardNotFound(f"no serial port at {where}")
    try:
        return serial.Serial(
            path, baud, timeout=READ_TIMEOUT_S, write_timeout=WRITE_TIMEOUT_S, exclusive=True
        )
    except serial.SerialException as e:
        if "exclusively lock" in str(e) or e.errno in (errno.EBUSY, errno.EAGAIN):
            raise BoardBusy(f"{path} is in use by another program") from e
        raise BoardNotFound(f"cannot open {path}: {e}") from e
    except (OSError, ValueError) as e:
        raise BoardNotFound(f"cannot open {path}: {e}") from e


def open_with_backoff(
    port: str | None, baud: int, usb_ids: tuple[str, ...], timeout_s: float
) -> serial.Serial:
    """Keep trying `open_port`, waiting 50 ms, 100 ms, … up to 1 s between tries."""
    deadline = time.monotonic() + timeout_s
    delay = BACKOFF_FIRST_S
    while True:
        try:
            return open_port(port, baud, usb_ids)
        except (BoardNotFound, BoardBusy) as e:
            left = deadline - time.monotonic()
            if left <= 0:
                e.args = (f"{e.args[0]} (gave up after {timeout_s:g} s of retries)",)
                raise
            time.sleep(min(delay, left))
            delay = min(2 * delay, BACKOFF_MAX_S)
