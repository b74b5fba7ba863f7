"""Open a camera or a video file through OpenCV, set the mode, and say what was achieved.

A camera goes through V4L2: FOURCC MJPG first (it decides which sizes and rates the
camera offers), then the size, then the rate, and CONVERT_RGB off so that `read()`
returns the driver's buffer, a 1×N row of the camera's own JPEG bytes.

A video file goes through FFMPEG. There CONVERT_RGB = 0 does *not* give JPEG bytes: for
an MJPG .avi the backend still decodes and hands back the luma plane alone as an H×W
8-bit image (and logs "unsupported picture format: yuvj420p"). `CAP_PROP_FORMAT = -1`
(raw stream) is what returns the file's packets, which for MJPG are the JPEG frames
exactly as written. Files in other codecs are decoded to BGR and encoded once here,
counted in the camera's stats.
"""

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from rig.camera.errors import CameraModeNotAchieved, CameraOpenFailed

MJPG = "MJPG"
# the payload a capture hands back, as `describe()` names it
CAMERA_JPEG = "the camera's own JPEG"
FILE_JPEG = "the file's JPEG packets"
REENCODED = "decoded by OpenCV and encoded once to JPEG here"


@dataclass(frozen=True)
class CaptureMode:
    """What `connect()` achieved, checked against what the rig file asked for."""

    source: str
    is_file: bool
    backend: str
    fourcc: str
    width: int
    height: int
    fps: float
    payload: str
    frame_count: int | None = None

    def summary(self) -> str:
        frames = f", {self.frame_count} frames" if self.frame_count else ""
        kind = "video file " if self.is_file else ""
        return (
            f"{kind}{self.source} ({self.backend}): {self.fourcc} {self.width}×{self.height} "
            f"at {self.fps:g} fps{frames}; frames are {self.payload}"
        )


def is_device(device: str) -> bool:
    """A V4L2 device (an index or a /dev path) rather than a video file."""
    return device.isdigit() or device.startswith("/dev/")


def open_capture(
    device: str, width: int, height: int, fps: float
) -> tuple[cv2.VideoCapture, CaptureMode]:
    """Open `device` in the requested mode; a CameraError says what differs and what to do."""
    if is_device(device):
        cap, mode = _open_v4l2(device, width, height, fps)
        hint = (
            f"List the modes it offers with `v4l2-ctl -d {device} --list-formats-ext` and put "
            "an MJPG one in the rig file's [camera] width, height and fps"
        )
    else:
        cap, mode = _open_file(device)
        hint = (
            f"Set the rig file's [camera] width = {mode.width}, height = {mode.height}, "
            f"fps = {mode.fps:g} to replay this file, or record one in the rig's mode"
        )
    wrong_fourcc = not mode.is_file and mode.fourcc != MJPG
    wrong_size = (mode.width, mode.height) != (width, height)
    wrong_rate = abs(mode.fps - fps) > 0.01 * fps
    if wrong_fourcc or wrong_size or wrong_rate:
        cap.release()
        raise CameraModeNotAchieved(
            device,
            f"asked for MJPG {width}×{height} at {fps:g} fps, got {mode.fourcc} "
            f"{mode.width}×{mode.height} at {mode.fps:g} fps",
            hint,
        )
    return cap, mode


def _open_v4l2(device: str, width: int, height: int, fps: float):
    cap = cv2.VideoCapture(int(device) if device.isdigit() else device, cv2.CAP_V4L2)
    if not cap.isOpened():
        raise CameraOpenFailed(device, "V4L2 could not open the camera")
    # the order matters: the pixel format decides which sizes and rates exist
    cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter.fourcc(*MJPG))
    cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
    cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
    cap.set(cv2.CAP_PROP_FPS, fps)
    cap.set(cv2.CAP_PROP_CONVERT_RGB, 0)
    return cap, _mode(cap, device, is_file=False, payload=CAMERA_JPEG)


def _open_file(path: str):
    if not Path(path).is_file():
        raise CameraOpenFailed(
            path,
            "no such video file",
            "Give a /dev/video* device or an existing file in the rig file's [camera] device",
        )
    cap = cv2.VideoCapture(path, cv2.CAP_FFMPEG)
    if not cap.isOpened():
        raise CameraOpenFailed(
            path, "OpenCV's FFMPEG backend cannot read this file", "Is it a video?"
        )
    raw = _fourcc(cap) == MJPG and cap.set(cv2.CAP_PROP_FORMAT, -1)
    count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    return cap, _mode(
        cap, path, is_file=True, payload=FILE_JPEG if raw else REENCODED, frame_count=count
    )


def _fourcc(cap: cv2.VideoCapture) -> str:
    code = int(cap.get(cv2.CAP_PROP_FOURCC))
    return code.to_bytes(4, "little").decode("ascii", "replace").strip("\x00") or "?"


def _mode(cap, source: str, is_file: bool, payload: str, frame_count=None) -> CaptureMode:
    return CaptureMode(
        source=source,
        is_file=is_file,
        backend=cap.getBackendName(),
        fourcc=_fourcc(cap),
        width=int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
        height=int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
        fps=float(cap.get(cv2.CAP_PROP_FPS)),
        payload=payload,
        frame_count=frame_count,
    )


def frame_bytes(frame: np.ndarray, jpeg_quality: int) -> tuple[bytes, bool]:
    """The JPEG bytes of what `read()` returned, and whether they had to be encoded here.

    A 1×N row is a buffer of encoded bytes, passed on as is; an H×W×3 image was decoded by
    the backend and is encoded once. Anything else (FFMPEG's luma-only plane) is refused
    with ValueError, because neither its colour nor its original bytes can be recovered.
    """
    if frame.ndim == 2 and frame.shape[0] == 1 and frame.dtype == np.uint8:
        return frame.tobytes(), False
    if frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8:
        ok, buf = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
        if not ok:
            raise ValueError("OpenCV could not encode the frame as JPEG")
        return buf.tobytes(), True
    raise ValueError(f"a {frame.dtype} frame of shape {frame.shape} is neither JPEG nor BGR")
