"""JPEG frames spliced from restart segments, so that a frame encodes only what changed.

A baseline JPEG written with a restart interval is a header followed by entropy-coded
segments of `restart` MCUs each, separated by RST0…RST7 markers. Every segment starts
with fresh DC predictions and ends on a byte boundary, and a segment's bytes depend only
on its own pixels and the header's tables. So segments encoded from different images of
the same size, quality and subsampling can be put together into one valid frame: the
camera encodes the blocks the fruit moved through and reuses encodings of blocks whose
noiseless content it has seen before (`camera_real`).

The encoder is libjpeg-turbo through OpenCV (`cv2.imencode` writes restart markers;
quality and 4:2:0 subsampling as the camera's, the standard Huffman tables; it releases
the GIL). Chroma is subsampled by averaging inside each MCU and the colour conversion
is per pixel, so a region's segments are exactly those of the same pixels in a whole
frame.
"""

import re

import cv2
import numpy as np

MCU = 16  # 4:2:0: one MCU is 16×16 luma pixels
MAX_RESTART_MCUS = 8
_RST = re.compile(rb"\xff[\xd0-\xd7]")
_MARKERS = [bytes((0xFF, 0xD0 + k)) for k in range(8)]
_EOI = b"\xff\xd9"


class SegmentedJpeg:
    """Encodes regions of a `width`×`height` frame into its restart segments, and splices."""

    def __init__(self, width: int, height: int, quality: int) -> None:
        if width % 2 or height % 2:
            raise ValueError(f"a 4:2:0 frame needs even sides, not {width}x{height}")
        self.width, self.height = width, height
        mcu_cols = -(-width // MCU)
        self.rows = -(-height // MCU)
        self.restart = max(k for k in range(1, MAX_RESTART_MCUS + 1) if mcu_cols % k == 0)
        self.cols = mcu_cols // self.restart  # segments per MCU row
        self.segment_width = self.restart * MCU
        self.count = self.rows * self.cols
        self._params = [
            cv2.IMWRITE_JPEG_QUALITY,
            int(quality),
            cv2.IMWRITE_JPEG_RST_INTERVAL,
            self.restart,
            cv2.IMWRITE_JPEG_SAMPLING_FACTOR,
            cv2.IMWRITE_JPEG_SAMPLING_FACTOR_420,
        ]
        data = self._imencode(np.zeros((height, width, 3), np.uint8))
        self.header = data[: _scan_start(data)]
        markers = [_MARKERS[k % 8] for k in range(self.count - 1)] + [_EOI]
        self._parts: list[bytes] = [self.header] * (2 * self.count + 1)
        self._parts[2::2] = markers

    def pixels(self, r0: int, c0: int, r1: int, c1: int) -> tuple[int, int, int, int]:
        """The pixel box (x0, y0, x1, y1) of segment rows r0..r1-1 and columns c0..c1-1."""
        return (
            c0 * self.segment_width,
            r0 * MCU,
            min(self.width, c1 * self.segment_width),
            min(self.height, r1 * MCU),
        )

    def cover(self, box: tuple[int, int, int, int]) -> tuple[int, int, int, int]:
        """The segment rows and columns (r0, c0, r1, c1) that cover the pixel box."""
        x0, y0, x1, y1 = box
        return (
            max(0, y0 // MCU),
            max(0, x0 // self.segment_width),
            min(self.rows, -(-y1 // MCU)),
            min(self.cols, -(-x1 // self.segment_width)),
        )

    def encode(self, bgr: np.ndarray) -> list[bytes]:
        """The segments of a region's pixels (its box from `pixels`), in raster order."""
        data = self._imencode(bgr)
        segments = _RST.split(data[_scan_start(data) : -2])
        rows = -(-bgr.shape[0] // MCU)
        cols = -(-bgr.shape[1] // self.segment_width)
        if len(segments) != rows * cols:
            raise ValueError(f"{len(segments)} restart segments for a {rows}x{cols} region")
        return segments

    def splice(self, segments: list[bytes]) -> bytes:
        """One frame from `count` segments in raster order."""
        if len(segments) != self.count:
            raise ValueError(f"{len(segments)} segments for a frame of {self.count}")
        # header, segment, marker, segment, marker, …: filled by slices, not a loop of
        # appends (a frame has hundreds of segments, and the render process makes ~1000
        # frames a trial)
        parts = self._parts.copy()
        parts[1::2] = segments
        return b"".join(parts)

    def _imencode(self, bgr: np.ndarray) -> bytes:
        ok, buf = cv2.imencode(".jpg", bgr, self._params)
        if not ok:
            raise ValueError("JPEG encoding failed")
        return buf.tobytes()


def _scan_start(data: bytes) -> int:
    """The offset of the first entropy-coded byte: just past the SOS segment's header."""
    i = 2  # past SOI
    while i + 4 <= len(data):
        if data[i] != 0xFF:
            raise ValueError("not a JPEG marker where one was expected")
        marker = data[i + 1]
        length = int.from_bytes(data[i + 2 : i + 4], "big")
        i += 2 + length
        if marker == 0xDA:  # SOS
            return i
    raise ValueError("no start of scan in the JPEG")
