"""OpenCVCamera through the real OpenCV capture path, on MJPG .avi files written here."""

import os
import struct
import threading
import time

import cv2
import numpy as np
import pytest

from rig.camera import CameraError, CameraStalled, OpenCVCamera, VideoFileEnded
from rig.camera import jpeg as jpeg_bytes
from rig.camera.timing import KERNEL, RECEIVE, CaptureClock, FrameTimeline
from rig.clock import MonotonicClock
from rig.errors import DeviceError, NotConnectedError
from rig.interfaces import Camera

W, H, FPS, N = 1280, 720, 30.0, 60
PERIOD_MS = 1000.0 / FPS


def _scene(i: int) -> np.ndarray:
    """A red disc that moves right by 15 px a frame on a dark background."""
    img = np.full((H, W, 3), 30, np.uint8)
    cv2.circle(img, (100 + 15 * i, 360), 60, (0, 0, 255), -1)
    return img


def _write_avi(path, n: int = N, fourcc: str = "MJPG") -> None:
    writer = cv2.VideoWriter(
        str(path), cv2.CAP_FFMPEG, cv2.VideoWriter_fourcc(*fourcc), FPS, (W, H)
    )
    if not writer.isOpened():
        pytest.fail(f"this OpenCV build cannot write {fourcc} .avi files")
    for i in range(n):
        writer.write(_scene(i))
    writer.release()


def _chunks(buf: bytes, start: int, end: int):
    while start + 8 <= end:
        size = struct.unpack_from("<I", buf, start + 4)[0]
        yield buf[start : start + 4], start, size
        start += 8 + size + (size & 1)


def _avi_frames(path) -> tuple[bytes, list[bytes]]:
    """The header list and the video chunks of an AVI that OpenCV wrote."""
    buf = path.read_bytes()
    lists = {}
    for fid, off, size in _chunks(buf, 12, len(buf)):
        if fid == b"LIST":
            lists[buf[off + 8 : off + 12]] = buf[off : off + 8 + size + (size & 1)]
    movi = lists[b"movi"]
    frames = [
        movi[o + 8 : o + 8 + s] for fid, o, s in _chunks(movi, 12, len(movi)) if fid == b"00dc"
    ]
    return lists[b"hdrl"], frames


def _rewrite_avi(src, dst, replace: dict[int, bytes]) -> None:
    """Copy an AVI with some frames' bytes replaced; b"" is a dropped frame (a null chunk)."""
    hdrl, frames = _avi_frames(src)
    movi, index = bytearray(b"movi"), bytearray()
    for i, data in enumerate(frames):
        data = replace.get(i, data)
        index += b"00dc" + struct.pack("<III", 0x10 if data else 0, len(movi), len(data))
        movi += b"00dc" + struct.pack("<I", len(data)) + data + b"\0" * (len(data) & 1)
    body = b"AVI " + hdrl + b"LIST" + struct.pack("<I", len(movi)) + bytes(movi)
    body += b"idx1" + struct.pack("<I", len(index)) + bytes(index)
    dst.write_bytes(b"RIFF" + struct.pack("<I", len(body)) + body)


def _strip_dht(data: bytes) -> bytes:
    out, i = bytearray(data[:2]), 2
    while data[i + 1] != 0xDA:
        length = int.from_bytes(data[i + 2 : i + 4], "big")
        if data[i + 1] != 0xC4:
            out += data[i : i + 2 + length]
        i += 2 + length
    return bytes(out + data[i:])


@pytest.fixture(scope="module")
def avi(tmp_path_factory):
    path = tmp_path_factory.mktemp("video") / "moving_disc.avi"
    _write_avi(path)
    return path


def _replay(path, paced=False, timeout_s=20.0, **kwargs):
    """Replay a file to its end; return the samples and the (closed) camera."""
    camera = OpenCVCamera(str(path), MonotonicClock(), W, H, FPS, paced=paced, **kwargs)
    samples = []
    camera.connect()
    try:
        camera.subscribe(samples.append)
        if not camera.wait_until_stopped(timeout_s):
            pytest.fail(f"replay of {path.name} did not finish in {timeout_s} s")
    finally:
        camera.close()
    return samples, camera


def _disc_x(jpeg: bytes) -> float:
    img = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    red = (img[:, :, 2] > 150) & (img[:, :, 1] < 100)
    return float(np.nonzero(red)[1].mean())


def test_declares_features_before_connect_and_refuses_subscribers_until_then(avi):
    camera = OpenCVCamera(str(avi), MonotonicClock())
    assert isinstance(camera, Camera)
    assert camera.topic == "/camera/image" and camera.rate_hz == FPS
    assert camera.features[0].shape == (H, W, 3) and camera.features[0].dtype == "jpeg"
    with pytest.raises(NotConnectedError, match="connect"):
        camera.subscribe(lambda sample: None)


def test_file_frames_are_the_files_own_jpeg_bytes_in_order(avi):
    samples, camera = _replay(avi)
    _, written = _avi_frames(avi)
    assert len(samples) == N
    assert [s.payload.jpeg for s in samples] == written  # untouched, byte for byte
    for s in samples[::10]:
        img = cv2.imdecode(np.frombuffer(s.payload.jpeg, np.uint8), cv2.IMREAD_COLOR)
        assert img.shape == (H, W, 3)
        assert (s.payload.width, s.payload.height) == (W, H)
    xs = [_disc_x(s.payload.jpeg) for s in samples]
    assert all(b > a for a, b in zip(xs, xs[1:], strict=False))
    stats = camera.stats()
    assert (stats["published"], camera.dropped) == (N, 0)
    assert (stats["reencoded"], stats["tables_inserted"]) == (0, 0)
    assert "the file's JPEG packets" in camera.describe()


def test_rate_from_the_timestamps_is_the_files_30_fps(avi):
    samples, camera = _replay(avi)
    gaps_ms = np.diff([s.log_time_ns for s in samples]) / 1e6
    assert gaps_ms == pytest.approx(np.full(N - 1, PERIOD_MS), abs=0.01)
    assert camera.measured_fps == pytest.approx(FPS, abs=0.01)
    assert "MJPG 1280×720 at 30 fps" in camera.describe()


def test_paced_replay_keeps_the_files_spacing_on_the_wall_clock(tmp_path):
    path = tmp_path / "short.avi"
    _write_avi(path, n=10)
    samples, _ = _replay(path, paced=True)
    span_s = (samples[-1].publish_time_ns - samples[0].publish_time_ns) / 1e9
    assert span_s >= 9 / FPS - 0.005  # never early; a loaded host may be late
    assert all(s.log_time_ns <= s.publish_time_ns for s in samples)


def test_close_interrupts_a_paced_replay(avi):
    camera = OpenCVCamera(str(avi), MonotonicClock(), paced=True)
    first = threading.Event()
    camera.connect()
    camera.subscribe(lambda sample: first.set())
    assert first.wait(5)
    started = time.monotonic()
    camera.close()
    assert camera.wait_until_stopped(2) and time.monotonic() - started < 1.0
    assert camera.stats()["published"] < N


def test_missing_frames_are_counted_from_gaps_in_the_timestamps(avi, tmp_path):
    gappy = tmp_path / "gappy.avi"
    _rewrite_avi(avi, gappy, {10: b"", 11: b"", 12: b"", 30: b""})  # AVI's dropped frames
    samples, camera = _replay(gappy)
    stats = camera.stats()
    assert len(samples) == N - 4
    assert (stats["missing"], stats["unusable"], camera.dropped) == (4, 0, 4)
    assert camera.measured_fps < FPS
    assert "4 missing" in camera.describe()


def test_frames_that_cannot_be_handed_on_are_counted(avi, tmp_path):
    _, written = _avi_frames(avi)
    broken = tmp_path / "broken.avi"
    _rewrite_avi(avi, broken, {5: written[5][: len(written[5]) // 2], 6: b"not a jpeg"})
    samples, camera = _replay(broken)
    stats = camera.stats()
    assert len(samples) == N - 2
    assert (stats["missing"], stats["unusable"], camera.dropped) == (0, 2, 2)


def test_end_of_file_is_reported_as_its_own_fault(avi):
    _, camera = _replay(avi)
    with pytest.raises(VideoFileEnded, match=f"ended after {N} frames") as raised:
        camera.check()
    assert isinstance(raised.value, DeviceError) and raised.value.hint
    again = []
    camera.connect()  # connecting again starts the file again
    camera.subscribe(again.append)
    assert camera.wait_until_stopped(20) and len(again) == N
    assert camera.stats()["published"] == 2 * N  # counted since the camera was made
    with pytest.raises(VideoFileEnded):
        camera.subscribe(lambda sample: None)
    camera.close()


def test_a_file_replay_waits_for_its_first_subscriber(avi):
    camera = OpenCVCamera(str(avi), MonotonicClock(), paced=False, stall_timeout_s=0.05)
    camera.connect()
    assert not camera.wait_until_stopped(0.2)
    camera.check()  # waiting for a subscriber is not a stall
    camera.close()
    assert camera.stats()["published"] == 0


def test_frames_without_huffman_tables_get_the_standard_ones():
    img = _scene(3)
    original = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])[1].tobytes()
    stripped = _strip_dht(original)
    assert jpeg_bytes.scan_offset(stripped)[1] is False
    repaired, inserted = jpeg_bytes.with_huffman_tables(stripped)
    assert inserted and repaired != stripped
    decode = lambda b: cv2.imdecode(np.frombuffer(b, np.uint8), cv2.IMREAD_COLOR)  # noqa: E731
    assert np.array_equal(decode(repaired), decode(original))
    # the scan itself is a byte copy
    assert repaired.endswith(stripped[jpeg_bytes.scan_offset(stripped)[0] :])
    same, inserted = jpeg_bytes.with_huffman_tables(original)
    assert same is original and not inserted


def test_camera_inserts_the_tables_where_a_frame_lacks_them(avi, tmp_path):
    _, written = _avi_frames(avi)
    no_dht = tmp_path / "no_dht.avi"
    _rewrite_avi(avi, no_dht, {i: _strip_dht(f) for i, f in enumerate(written[:20])})
    samples, camera = _replay(no_dht)
    assert camera.stats()["tables_inserted"] == 20 and len(samples) == N
    for s in samples[:20:5]:
        img = cv2.imdecode(np.frombuffer(s.payload.jpeg, np.uint8), cv2.IMREAD_COLOR)
        assert img is not None and img.shape == (H, W, 3)
    assert samples[30].payload.jpeg == written[30]


def test_decoded_frames_from_other_codecs_are_encoded_once_and_counted(tmp_path):
    path = tmp_path / "mpeg4.avi"
    _write_avi(path, n=8, fourcc="mp4v")
    samples, camera = _replay(path)
    assert len(samples) == 8 and camera.stats()["reencoded"] == 8
    img = cv2.imdecode(np.frombuffer(samples[0].payload.jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert img.shape == (H, W, 3)
    assert "encoded once to JPEG here" in camera.describe() and "8 re-encoded" in camera.describe()


def test_a_mode_the_file_does_not_have_fails_at_connect_with_what_it_has(avi):
    camera = OpenCVCamera(str(avi), MonotonicClock(), 640, 480, 30.0)
    with pytest.raises(CameraError, match="got MJPG 1280×720 at 30 fps") as raised:
        camera.connect()
    assert "width = 1280" in raised.value.hint


def test_a_missing_file_says_what_to_give_instead(tmp_path):
    with pytest.raises(CameraError, match="no such video file.*/dev/video"):
        OpenCVCamera(str(tmp_path / "nope.avi"), MonotonicClock()).connect()


def test_a_failing_subscriber_stops_the_reader_and_is_reraised(avi):
    camera = OpenCVCamera(str(avi), MonotonicClock(), paced=False)
    camera.connect()

    def bad(sample):
        raise ValueError("boom")

    camera.subscribe(bad)
    assert camera.wait_until_stopped(10)
    with pytest.raises(CameraError, match="raised ValueError") as raised:
        camera.check()
    assert isinstance(raised.value.__cause__, ValueError)
    camera.close()


def test_no_frames_for_the_stall_timeout_is_a_fault(avi):
    """The reader held up (here by a subscriber) looks like a camera that stopped."""
    camera = OpenCVCamera(str(avi), MonotonicClock(), paced=True, stall_timeout_s=0.1)
    held, release = threading.Event(), threading.Event()
    camera.connect()
    camera.subscribe(lambda sample: (held.set(), release.wait(10)))
    try:
        assert held.wait(5)
        deadline = time.monotonic() + 5
        with pytest.raises(CameraStalled, match="no frame for"):
            while time.monotonic() < deadline:
                camera.check()
                time.sleep(0.01)
    finally:
        release.set()
        camera.close()


def test_kernel_timestamps_map_onto_the_session_clock():
    clock = CaptureClock(is_file=False, monotonic_to_session=lambda t: t - 5_000_000_000)
    received = 1_000_000_000
    assert clock.capture_ns(5_980.0, received) == 980_000_000  # 20 ms queued
    assert clock.source == KERNEL
    odd = CaptureClock(is_file=False, monotonic_to_session=lambda t: t)
    assert odd.capture_ns(1.7e12, received) == received  # a driver on another clock
    assert odd.source == RECEIVE and odd.capture_ns(5.0, received + 7) == received + 7


def test_timeline_counts_frames_lost_in_gaps():
    timeline = FrameTimeline(30.0)
    period = 1e9 / 30
    times = [0, period, 2 * period, 5 * period, 6 * period, 6 * period + 1.4 * period]
    lost = [timeline.add(round(t)) for t in times]
    assert lost == [0, 0, 0, 2, 0, 0] and timeline.missing == 2


def test_a_camera_that_is_not_there_says_what_to_check():
    camera = OpenCVCamera("/dev/video99", MonotonicClock())
    assert "not connected" in camera.describe()
    with pytest.raises(CameraError, match="V4L2 could not open") as raised:
        camera.connect()
    assert "v4l2-ctl --list-devices" in raised.value.hint


@pytest.mark.hardware
def test_a_real_camera_delivers_its_own_jpeg_at_30_fps():
    device = os.environ.get("RIG_CAMERA_DEVICE")
    if not device:
        pytest.skip("set RIG_CAMERA_DEVICE=/dev/videoN to test the real camera")
    clock = MonotonicClock()
    camera = OpenCVCamera(device, clock)
    samples, enough = [], threading.Event()
    camera.connect()
    try:
        camera.subscribe(lambda s: (samples.append(s), len(samples) >= 90 and enough.set()))
        assert enough.wait(10), camera.describe()
        camera.check()
    finally:
        camera.close()
    print(camera.describe())
    assert camera.timestamps == KERNEL and camera.stats()["reencoded"] == 0
    assert camera.measured_fps == pytest.approx(FPS, rel=0.05)
    for s in samples[::30]:
        img = cv2.imdecode(np.frombuffer(s.payload.jpeg, np.uint8), cv2.IMREAD_COLOR)
        assert img.shape == (H, W, 3)
        assert 0 <= s.publish_time_ns - s.log_time_ns < 200_000_000
