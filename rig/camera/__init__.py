"""The real gripper camera: OpenCV capture of a USB MJPG camera, or of a video file."""

from rig.camera.capture import CaptureMode
from rig.camera.errors import (
    CameraError,
    CameraModeNotAchieved,
    CameraOpenFailed,
    CameraStalled,
    CameraStoppedDelivering,
    CameraSubscriberFailed,
    VideoFileEnded,
)
from rig.camera.opencv import OpenCVCamera

__all__ = [
    "CameraError",
    "CameraModeNotAchieved",
    "CameraOpenFailed",
    "CameraStalled",
    "CameraStoppedDelivering",
    "CameraSubscriberFailed",
    "CaptureMode",
    "OpenCVCamera",
    "VideoFileEnded",
]
