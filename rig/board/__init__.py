"""The real sensor board: an Arduino Mega over USB serial, and its wire format."""

from rig.board.calibration import CalibrationError, ImuCalibration, calibrate_imu
from rig.board.clockfit import ClockFit, FitSnapshot
from rig.board.driver import ArduinoBoard
from rig.board.faults import (
    BoardBusy,
    BoardError,
    BoardNoHello,
    BoardNotFound,
    BoardProtocolMismatch,
    BoardReaderCrashed,
    BoardReset,
    BoardStalled,
    BoardUnplugged,
)
from rig.board.outputs import BoardOutput
from rig.board.stats import BoardStats

__all__ = [
    "ArduinoBoard",
    "BoardBusy",
    "BoardError",
    "BoardNoHello",
    "BoardNotFound",
    "BoardOutput",
    "BoardProtocolMismatch",
    "BoardReaderCrashed",
    "BoardReset",
    "BoardStalled",
    "BoardStats",
    "BoardUnplugged",
    "CalibrationError",
    "ClockFit",
    "FitSnapshot",
    "ImuCalibration",
    "calibrate_imu",
]
