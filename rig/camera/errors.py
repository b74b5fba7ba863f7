"""Faults of the camera backend: each class has its own code (OpenCV reports none) and hint."""

from rig.errors import DeviceFault


class CameraError(DeviceFault):
    """The camera could not be opened, set up, or read."""


class CameraOpenFailed(CameraError):
    """The camera or the video file cannot be opened."""

    code = 1
    hint = (
        "Is it plugged in (`v4l2-ctl --list-devices`), may this user read it (group "
        "video), is another program using it?"
    )


class CameraModeNotAchieved(CameraError):
    """The camera or file does not give the size, rate or pixel format the rig file asks for."""

    code = 2
    hint = "Put a mode the camera offers in the rig file's [camera] width, height and fps"


class CameraStoppedDelivering(CameraError):
    """The camera stopped handing out frames."""

    code = 3
    hint = (
        "Is it still plugged in (`v4l2-ctl --list-devices`)? Plug it back in, then resume "
        "the session"
    )


class CameraStalled(CameraError):
    """No frame arrived for longer than the stall timeout."""

    code = 4
    hint = (
        "Is the camera still plugged in and not claimed by another program? Then resume the session"
    )


class VideoFileEnded(CameraError):
    """A replayed video file has no more frames: the normal end of a file, reported."""

    code = 5
    hint = "Replay a longer file, or set [camera] loop = true in the rig file"


class CameraSubscriberFailed(CameraError):
    """Something fed with the camera's frames raised: the camera stopped publishing."""

    code = 6
    hint = "This is a bug in what records or shows the frames: report it with the traceback"
