"""Faults of the camera backend; each says what to do next."""

from rig.errors import DeviceError

# our own codes: OpenCV reports no vendor error numbers
OPEN_FAILED = 1
MODE_NOT_ACHIEVED = 2
STOPPED_DELIVERING = 3
STALLED = 4
FILE_ENDED = 5
SUBSCRIBER_FAILED = 6


class CameraError(DeviceError):
    """The camera could not be opened, set up, or read."""


class CameraStalled(CameraError):
    """No frame arrived for longer than the stall timeout."""


class VideoFileEnded(CameraError):
    """A replayed video file has no more frames: the normal end of a file, reported."""
