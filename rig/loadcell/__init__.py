"""The real load-cell backends: the bridge ADC on the sensor board, and a serial amplifier."""

from rig.loadcell.board_adc import BoardAdcLoadCell
from rig.loadcell.errors import (
    LoadCellDisconnected,
    LoadCellError,
    LoadCellNoCounts,
    LoadCellNotStreaming,
    LoadCellOpenFailed,
    LoadCellStalled,
    LoadCellSubscriberFailed,
    LoadCellTareTimeout,
)
from rig.loadcell.serial_amplifier import SerialLoadCell

__all__ = [
    "BoardAdcLoadCell",
    "LoadCellDisconnected",
    "LoadCellError",
    "LoadCellNoCounts",
    "LoadCellNotStreaming",
    "LoadCellOpenFailed",
    "LoadCellStalled",
    "LoadCellSubscriberFailed",
    "LoadCellTareTimeout",
    "SerialLoadCell",
]
