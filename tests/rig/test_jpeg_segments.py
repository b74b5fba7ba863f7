"""Frames spliced from JPEG restart segments: a region encodes to the whole frame's bytes."""

import cv2
import numpy as np

from rig.sim.twins.jpeg_segments import SegmentedJpeg


def _noisy(rng, h, w):
    return rng.integers(0, 255, (h, w, 3), dtype=np.uint8)


def test_a_regions_segments_are_the_whole_frames_and_splice_into_a_valid_frame():
    rng = np.random.default_rng(3)
    jp = SegmentedJpeg(320, 180, 85)  # 180 is not a whole number of MCU rows
    a, b = _noisy(rng, 180, 320), _noisy(rng, 180, 320)
    whole_a, whole_b = jp.encode(a), jp.encode(b)
    assert len(whole_a) == jp.count
    r0, c0, r1, c1 = jp.cover((100, 150, 200, 180))  # reaches the partial bottom row
    x0, y0, x1, y1 = jp.pixels(r0, c0, r1, c1)
    region = jp.encode(np.ascontiguousarray(b[y0:y1, x0:x1]))
    width = c1 - c0
    for r in range(r0, r1):
        got = region[(r - r0) * width : (r - r0 + 1) * width]
        assert got == whole_b[r * jp.cols + c0 : r * jp.cols + c1]
    # a frame of a's segments with b's region in it decodes to a outside, b inside
    mixed = list(whole_a)
    for r in range(r0, r1):
        mixed[r * jp.cols + c0 : r * jp.cols + c1] = region[(r - r0) * width : (r - r0 + 1) * width]
    img = cv2.imdecode(np.frombuffer(jp.splice(mixed), np.uint8), cv2.IMREAD_COLOR)
    ref_a = cv2.imdecode(np.frombuffer(jp.splice(whole_a), np.uint8), cv2.IMREAD_COLOR)
    ref_b = cv2.imdecode(np.frombuffer(jp.splice(whole_b), np.uint8), cv2.IMREAD_COLOR)
    # (a decoder smooths chroma across block edges: compare 2 px away from the seam)
    inside = np.zeros((180, 320), bool)
    inside[y0 + 2 : y1 - 2, x0 + 2 : x1 - 2] = True
    outside = np.ones((180, 320), bool)
    outside[max(0, y0 - 2) : y1 + 2, max(0, x0 - 2) : x1 + 2] = False
    assert img.shape == (180, 320, 3)
    assert np.array_equal(img[inside], ref_b[inside])
    assert np.array_equal(img[outside], ref_a[outside])
