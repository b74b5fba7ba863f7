"""The gripper camera through OpenCV: a USB MJPG camera, or a video file replayed alike."""

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import cv2

from rig.camera import jpeg
from rig.camera.capture import CaptureMode, frame_bytes, is_device, open_capture
from rig.camera.errors import (
    CameraStalled,
    CameraStoppedDelivering,
    CameraSubscriberFailed,
    VideoFileEnded,
)
from rig.camera.timing import CaptureClock, FrameTimeline
from rig.features import Feature
from rig.interfaces import Clock, Subscriber, Unsubscribe
from rig.samples import CameraFrame, Sample
from rig.streaming import ThreadedDevice

# a camera can take a while to deliver its first frame after STREAMON
FIRST_FRAME_GRACE_S = 3.0


@dataclass(eq=False)
class _Capture:
    """An open capture and how its frames are timed; released by its own reader.

    A closing reader may be blocked in V4L2's select (up to 10 s): `close()` stops
    waiting for it after `rig.streaming.JOIN_TIMEOUT_S`, and the reader releases the
    capture when it wakes.
    """

    cap: cv2.VideoCapture
    mode: CaptureMode
    clock: CaptureClock


class OpenCVCamera(ThreadedDevice[_Capture]):
    """Publishes `/camera/image` frames from a V4L2 camera or a video file.

    Args:
        device: `/dev/video0` (or an index) for a camera; any other path is a video file.
        clock: the session clock (`now_ns()`), for receive times.
        width, height, fps: the mode to ask for; `connect()` fails if it is not achieved.
        paced: replay a file at its own frame rate on the wall clock (False: as fast as
            the reader can go). A camera is paced by itself.
        loop: start a file again when it ends, with timestamps running on.
        monotonic_to_session: maps CLOCK_MONOTONIC nanoseconds (the kernel's frame
            timestamps) to the session clock; default `clock.to_session_ns`, or else the
            offset between `clock.now_ns()` and `time.monotonic_ns()` at connect.
        stall_timeout_s: `check()` raises CameraStalled when no frame came for this long.
        jpeg_quality: used only where a backend hands decoded images.
    """

    topic = "/camera/image"
    message_type = CameraFrame
    subscriber_fault = CameraSubscriberFailed

    def __init__(
        self,
        device: str,
        clock: Clock,
        width: int = 1280,
        height: int = 720,
        fps: float = 30.0,
        *,
        paced: bool = True,
        loop: bool = False,
        monotonic_to_session: Callable[[int], int] | None = None,
        stall_timeout_s: float = 1.0,
        jpeg_quality: int = 95,
    ) -> None:
        super().__init__()
        self.device = str(device)
        self.name = f"camera {self.device}"
        self.clock = clock
        self.width, self.height, self.rate_hz = width, height, fps
        self.paced = paced
        # a file replayed from the start when it ends, its timestamps running on: how the
        # wire-level simulated rig gives a camera stream as long as a session
        self.loop = loop
        self.stall_timeout_s = stall_timeout_s
        self.jpeg_quality = jpeg_quality
        self.features = (
            Feature("image", "jpeg", (height, width, 3), "", "gripper camera, its own JPEG"),
        )
        self.mode: CaptureMode | None = None
        self._to_session = monotonic_to_session
        self._subscribed = threading.Event()
        self._timeline = FrameTimeline(self.rate_hz)
        self._capture_clock: CaptureClock | None = None
        # counters since the camera was made; `missing` adds up each connection's timeline
        self._published = self._unusable = self._reencoded = self._tables = 0
        self._missing_before = 0
        self._last_frame_s = 0.0

    # --- what callers use ------------------------------------------------------------

    def subscribe(self, callback: Subscriber) -> Unsubscribe:
        """Receive every published frame on the reader thread; keep the callback short."""
        unsubscribe = super().subscribe(callback)
        if self.mode is not None and self.mode.is_file and not self._subscribed.is_set():
            self._last_frame_s = time.monotonic() + FIRST_FRAME_GRACE_S
        self._subscribed.set()
        return unsubscribe

    def check(self) -> None:
        """Raise the reader's fault, if any, or CameraStalled if frames stopped coming."""
        mode = self.mode
        waiting = mode is not None and mode.is_file and not self._subscribed.is_set()
        if self.fault is None and self._connected and self._reader_running and not waiting:
            silent_s = time.monotonic() - self._last_frame_s
            if silent_s > self.stall_timeout_s and self._store_fault(
                CameraStalled(self.name, f"no frame for {silent_s:.1f} s")
            ):
                self._stop_reading()
        super().check()

    def stats(self) -> dict[str, int]:
        """Frames published, missing (gaps of over 1.5 periods), unusable (not a complete
        JPEG), re-encoded (decoded by the backend) and given the standard Huffman table."""
        return {
            "published": self._published,
            "missing": self._missing_before + self._timeline.missing,
            "unusable": self._unusable,
            "reencoded": self._reencoded,
            "tables_inserted": self._tables,
        }

    @property
    def dropped(self) -> int:
        """Frames a recording lacks: missing plus unusable."""
        counts = self.stats()
        return counts["missing"] + counts["unusable"]

    @property
    def measured_fps(self) -> float | None:
        """Delivered frames per second of capture time since connecting (None before 2)."""
        return self._timeline.measured_fps

    @property
    def timestamps(self) -> str:
        """Where the capture times come from: the kernel, the file, or the receive time."""
        return self._capture_clock.source if self._capture_clock else ""

    def describe(self) -> str:
        """The achieved mode and what the reader has seen, for `rig check`."""
        if self.mode is None:
            kind = "camera" if is_device(self.device) else "video file"
            return f"{kind} {self.device}, not connected"
        s = self.stats()
        text = f"{self.mode.summary()}; capture times: {self.timestamps}"
        if self.mode.is_file:
            text += "; paced at the file's rate" if self.paced else "; read as fast as possible"
        if s["published"]:
            fps = f"{self.measured_fps:.2f}" if self.measured_fps else "?"
            text += f"; {s['published']} frames at {fps} fps, {s['missing']} missing"
            text += f", {s['unusable']} unusable"
            if s["reencoded"]:
                text += f", {s['reencoded']} re-encoded"
            if s["tables_inserted"]:
                text += f", {s['tables_inserted']} given the standard Huffman table"
        return text

    # --- the reader (see rig.streaming.ThreadedDevice) -------------------------------

    def _open_transport(self) -> _Capture:
        cap, mode = open_capture(self.device, self.width, self.height, self.rate_hz)
        to_session = self._to_session
        if to_session is None:
            offset = self.clock.now_ns() - time.monotonic_ns()
            to_session = lambda t: t + offset  # noqa: E731
        self.mode = mode
        self._missing_before += self._timeline.missing
        self._timeline = FrameTimeline(self.rate_hz)
        self._capture_clock = CaptureClock(mode.is_file, to_session)
        self._subscribed.clear()
        self._last_frame_s = time.monotonic() + FIRST_FRAME_GRACE_S
        self._wall_origin_ns: int | None = None
        self._loop_offset_ms = self._last_pos_ms = 0.0
        return _Capture(cap, mode, self._capture_clock)

    def _release(self, capture: _Capture) -> None:
        capture.cap.release()

    def _read_once(self, capture: _Capture, stop: threading.Event) -> None:
        cap, mode = capture.cap, capture.mode
        if mode.is_file and not self._subscribed.is_set():
            # a recording loses nothing by waiting: replay starts with the first subscriber
            self._subscribed.wait(0.05)
            return
        ok, frame = cap.read()
        received_ns = self.clock.now_ns()
        if stop.is_set():  # closed while read() blocked
            return
        if not ok or frame is None:
            if mode.is_file and self.loop and self._timeline.frames:
                cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                self._loop_offset_ms += self._last_pos_ms + 1000.0 / self.rate_hz
                return
            raise self._no_frame(mode)
        self._last_pos_ms = cap.get(cv2.CAP_PROP_POS_MSEC)
        pos_msec = self._last_pos_ms + self._loop_offset_ms
        if mode.is_file and self.paced:
            # the file's own spacing on the wall clock, interruptible by close()
            due_ns = round(pos_msec * 1e6)
            if self._wall_origin_ns is None:
                self._wall_origin_ns = time.monotonic_ns() - due_ns
            delay_s = (self._wall_origin_ns + due_ns - time.monotonic_ns()) / 1e9
            if delay_s > 0 and stop.wait(delay_s):
                return
            received_ns = self.clock.now_ns()
        t_ns = capture.clock.capture_ns(pos_msec, received_ns)
        self._timeline.add(t_ns)
        self._last_frame_s = time.monotonic()
        payload = self._payload(frame)
        if payload is None:
            return
        self._publish(Sample(self.topic, t_ns, received_ns, payload))
        self._published += 1

    def _payload(self, frame) -> CameraFrame | None:
        """The frame as published, or None (counted) if it cannot be handed on."""
        try:
            data, reencoded = frame_bytes(frame, self.jpeg_quality)
            data, inserted = jpeg.with_huffman_tables(data)
        except ValueError:
            self._unusable += 1
            return None
        if not jpeg.is_complete(data):
            self._unusable += 1
            return None
        self._reencoded += reencoded
        self._tables += inserted
        return CameraFrame(jpeg=data, width=self.width, height=self.height)

    def _no_frame(self, mode: CaptureMode) -> CameraStoppedDelivering | VideoFileEnded:
        frames = self._timeline.frames
        if mode.is_file:
            return VideoFileEnded(self.name, f"the video file ended after {frames} frames")
        return CameraStoppedDelivering(
            self.name, f"the camera stopped delivering frames after {frames}"
        )
