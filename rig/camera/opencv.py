"""The gripper camera through OpenCV: a USB MJPG camera, or a video file replayed alike."""

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cv2

from rig.camera import jpeg
from rig.camera.capture import CaptureMode, frame_bytes, is_device, open_capture
from rig.camera.errors import (
    FILE_ENDED,
    STALLED,
    STOPPED_DELIVERING,
    SUBSCRIBER_FAILED,
    CameraError,
    CameraStalled,
    VideoFileEnded,
)
from rig.camera.timing import CaptureClock, FrameTimeline
from rig.errors import NotConnectedError
from rig.features import Feature
from rig.publisher import Publisher
from rig.samples import CameraFrame, Sample

# a camera can take a while to deliver its first frame after STREAMON
FIRST_FRAME_GRACE_S = 3.0
# a closing reader may be blocked in V4L2's select (up to 10 s): wait this long, then let
# it release the capture on its own when it wakes
JOIN_TIMEOUT_S = 2.0


@dataclass(frozen=True)
class CameraStats:
    """What the reader did with the frames; `dropped` is what a recording lacks."""

    published: int
    missing: int  # never delivered: gaps of more than 1.5 frame periods
    unusable: int  # delivered, not handed on: not a complete JPEG
    reencoded: int  # decoded by the backend, encoded once to JPEG here
    tables_inserted: int  # frames that lacked a DHT and got the standard one
    measured_fps: float | None
    timestamps: str

    @property
    def dropped(self) -> int:
        return self.missing + self.unusable


class OpenCVCamera:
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

    def __init__(
        self,
        device: str,
        clock,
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
        self._to_session = monotonic_to_session or getattr(clock, "to_session_ns", None)
        self._publisher = Publisher()
        self._fault: BaseException | None = None
        self._fault_lock = threading.Lock()
        self._stop = threading.Event()
        self._stopped = threading.Event()
        self._subscribed = threading.Event()
        self._thread: threading.Thread | None = None
        self._reset_counters()

    def _reset_counters(self) -> None:
        self._timeline = FrameTimeline(self.rate_hz)
        self._capture_clock: CaptureClock | None = None
        self._published = self._unusable = self._reencoded = self._tables = 0
        self._last_frame_s = 0.0

    # --- lifecycle -------------------------------------------------------------------

    def connect(self) -> None:
        """Open the device in the requested mode and start the reader thread."""
        if self._thread is not None:
            return
        cap, self.mode = open_capture(self.device, self.width, self.height, self.rate_hz)
        to_session = self._to_session
        if to_session is None:
            offset = self.clock.now_ns() - time.monotonic_ns()
            to_session = lambda t: t + offset  # noqa: E731
        self._reset_counters()
        self._capture_clock = CaptureClock(self.mode.is_file, to_session)
        self._fault = None
        # fresh events: a reader left blocked by an earlier close() keeps its own
        self._stop, self._stopped = threading.Event(), threading.Event()
        self._subscribed.clear()
        self._last_frame_s = time.monotonic() + FIRST_FRAME_GRACE_S
        self._thread = threading.Thread(
            target=self._run,
            args=(cap, self._stop, self._stopped),
            name=f"reader {self.name}",
            daemon=True,
        )
        self._thread.start()

    def close(self) -> None:
        """Stop the reader; the capture is released by the reader itself."""
        if self._thread is None:
            return
        self._stop.set()
        self._thread.join(JOIN_TIMEOUT_S)
        self._thread = None
        self._publisher.clear()

    def __enter__(self) -> "OpenCVCamera":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- what callers use ------------------------------------------------------------

    def subscribe(self, callback: Callable[[Any], None]) -> Callable[[], None]:
        """Receive every published frame on the reader thread; keep the callback short."""
        if self._thread is None:
            raise NotConnectedError(self.name)
        self.check()
        unsubscribe = self._publisher.subscribe(callback)
        if self.mode is not None and self.mode.is_file and not self._subscribed.is_set():
            self._last_frame_s = time.monotonic() + FIRST_FRAME_GRACE_S
        self._subscribed.set()
        return unsubscribe

    def check(self) -> None:
        """Raise the reader's fault, if any, or CameraStalled if frames stopped coming."""
        waiting = self.mode is not None and self.mode.is_file and not self._subscribed.is_set()
        if self._fault is None and self._thread is not None and not self._stopped.is_set():
            silent_s = time.monotonic() - self._last_frame_s
            if silent_s > self.stall_timeout_s and not waiting:
                self._set_fault(
                    CameraStalled(
                        self.name,
                        STALLED,
                        f"no frame for {silent_s:.1f} s",
                        "Is the camera still plugged in and not claimed by another program? "
                        "close() and connect() again",
                    )
                )
        if self._fault is not None:
            raise self._fault

    def wait_until_stopped(self, timeout_s: float) -> bool:
        """Block until the reader has stopped (a fault, or a file's end); True if it has."""
        return self._stopped.wait(timeout_s)

    def stats(self) -> CameraStats:
        return CameraStats(
            published=self._published,
            missing=self._timeline.missing,
            unusable=self._unusable,
            reencoded=self._reencoded,
            tables_inserted=self._tables,
            measured_fps=self._timeline.measured_fps,
            timestamps=self._capture_clock.source if self._capture_clock else "",
        )

    def describe(self) -> str:
        """The achieved mode and what the reader has seen, for `rig check`."""
        if self.mode is None:
            kind = "camera" if is_device(self.device) else "video file"
            return f"{kind} {self.device}, not connected"
        s = self.stats()
        text = f"{self.mode.summary()}; capture times: {s.timestamps}"
        if self.mode.is_file:
            text += "; paced at the file's rate" if self.paced else "; read as fast as possible"
        if s.published:
            fps = f"{s.measured_fps:.2f}" if s.measured_fps else "?"
            text += f"; {s.published} frames at {fps} fps, {s.missing} missing"
            text += f", {s.unusable} unusable"
            if s.reencoded:
                text += f", {s.reencoded} re-encoded"
            if s.tables_inserted:
                text += f", {s.tables_inserted} given the standard Huffman table"
        return text

    # --- the reader thread -----------------------------------------------------------

    def _set_fault(self, error: BaseException) -> None:
        with self._fault_lock:
            if self._fault is None:
                self._fault = error
        self._stop.set()

    def _run(self, cap: cv2.VideoCapture, stop: threading.Event, stopped: threading.Event):
        try:
            self._read_frames(cap, stop)
        except BaseException as e:  # noqa: BLE001 - stored and re-raised by check()
            if not stop.is_set():  # a reader told to stop has no fault to report
                self._set_fault(e)
        finally:
            cap.release()
            stopped.set()

    def _read_frames(self, cap: cv2.VideoCapture, stop: threading.Event) -> None:
        mode, capture_clock = self.mode, self._capture_clock
        if mode is None or capture_clock is None:
            raise CameraError(self.name, STOPPED_DELIVERING, "reader started before connect()")
        wall_origin_ns = None
        loop_offset_ms = last_pos_ms = 0.0
        if mode.is_file:
            # a recording loses nothing by waiting: replay starts with the first subscriber
            while not self._subscribed.wait(0.05):
                if stop.is_set():
                    return
        while not stop.is_set():
            ok, frame = cap.read()
            received_ns = self.clock.now_ns()
            if stop.is_set():  # closed while read() blocked
                return
            if not ok or frame is None:
                if mode.is_file and self.loop and self._timeline.frames:
                    cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                    loop_offset_ms += last_pos_ms + 1000.0 / self.rate_hz
                    continue
                raise self._no_frame(mode)
            last_pos_ms = cap.get(cv2.CAP_PROP_POS_MSEC)
            pos_msec = last_pos_ms + loop_offset_ms
            if mode.is_file and self.paced:
                # the file's own spacing on the wall clock, interruptible by close()
                due_ns = round(pos_msec * 1e6)
                if wall_origin_ns is None:
                    wall_origin_ns = time.monotonic_ns() - due_ns
                delay_s = (wall_origin_ns + due_ns - time.monotonic_ns()) / 1e9
                if delay_s > 0 and stop.wait(delay_s):
                    return
                received_ns = self.clock.now_ns()
            t_ns = capture_clock.capture_ns(pos_msec, received_ns)
            self._timeline.add(t_ns)
            self._last_frame_s = time.monotonic()
            payload = self._payload(frame)
            if payload is None:
                continue
            sample = Sample(self.topic, t_ns, received_ns, payload)
            try:
                self._publisher.publish(sample)
            except Exception as e:
                raise CameraError(
                    self.name,
                    SUBSCRIBER_FAILED,
                    f"a subscriber of {self.topic} raised {e!r}; the camera stopped",
                    "Fix that subscriber, then close() and connect() again",
                ) from e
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

    def _no_frame(self, mode: CaptureMode) -> CameraError:
        if mode.is_file:
            return VideoFileEnded(
                self.name,
                FILE_ENDED,
                f"the video file ended after {self._timeline.frames} frames",
                "Replay a longer file, or close() and connect() to start it again",
            )
        return CameraError(
            self.name,
            STOPPED_DELIVERING,
            f"the camera stopped delivering frames after {self._timeline.frames}",
            "Is it still plugged in (`v4l2-ctl --list-devices`)? close() and connect() again",
        )
