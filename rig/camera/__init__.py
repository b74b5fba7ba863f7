"""The real gripper camera: OpenCV capture of a USB MJPG camera, or of a video file."""

from rig.camera.capture import CaptureMode
from rig.camera.errors import CameraError, CameraStalled, VideoFileEnded
from rig.camera.opencv import CameraStats, OpenCVCamera

__all__ = [
    "CameraError",
    "CameraStalled",
    "CameraStats",
    "CaptureMode",
    "OpenCVCamera",
    "VideoFileEnded",
]
