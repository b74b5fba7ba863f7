"""Camera features of the paper, per frame: centre of mass, pixel count, regions, PCA.

Every frame is decoded at reduced size (`reduce`: 1, 2, 4 or 8 through OpenCV's
`IMREAD_REDUCED_COLOR_*`, which skips most of the JPEG's DCT work), converted to HSV and
segmented: a pixel is fruit when its hue is in one of `hue_ranges` (OpenCV's 0–180 scale;
red wraps round 0) with saturation ≥ `min_saturation` and value ≥ `min_value`. With
`largest_blob` only the largest connected region counts (the paper's "blob").

- `camera_com_x`, `camera_com_y` (px): the blob's centre of mass in full-resolution
  pixel coordinates (x right, y down from the top-left corner); `empty_com` (0, 0) where
  there is no fruit — the pixel count says so.
- `camera_pixels` (px): the blob's area in full-resolution pixels (reduced count ×
  `reduce`²); 0 when the fruit has left the view.
- `camera_region_0` … `_6` (0/1): seven boxes stacked top to bottom along the image's
  vertical centre line (`region_axis = "horizontal"` lays them left to right along the
  horizontal one), each `region_width` of the image wide and 1/7 of it tall; a box is 1
  when at least `region_threshold` of its pixels are fruit.
- `camera_pca_0` … `_4`: the frame shrunk to `pca_size` (w, h) BGR, scaled to [0, 1],
  projected on the first `pca_components` principal components, fit on the training
  split's distinct frames only (at most `pca_max_frames` of them, drawn with the split
  seed; scikit-learn's randomized SVD seeded the same way).

A board sample from before a trial's first frame has no frame to hold: it gets the
"no frame yet" row (`no_frame_segment`: `empty_com`, no pixels, no region; PCA 0, the
mean frame), because that is all an online classifier knows at that moment
(`analysis.online`), and offline and online decisions must be the same.

Identical JPEG bytes give identical features, so results are cached per frame hash.
"""

import hashlib
from dataclasses import asdict, dataclass, field

import cv2
import numpy as np

from datasets.errors import DatasetError

_REDUCED = {
    1: cv2.IMREAD_COLOR,
    2: cv2.IMREAD_REDUCED_COLOR_2,
    4: cv2.IMREAD_REDUCED_COLOR_4,
    8: cv2.IMREAD_REDUCED_COLOR_8,
}


@dataclass(frozen=True)
class CameraConfig:
    """How frames become features; see the module docstring for each field."""

    reduce: int = 8
    # deep red through orange-red cherry tomatoes, red wrapping round 0: up to 10 left the
    # most orange-red fruit unsegmented (hue 11-12 at its 98th percentile in the
    # simulated study's training frames), and the blob found was clutter; 15 leaves a
    # margin for warmer light and white balance
    hue_ranges: tuple[tuple[int, int], ...] = ((0, 15), (170, 180))
    min_saturation: int = 100
    min_value: int = 50
    largest_blob: bool = True
    regions: int = 7
    region_axis: str = "vertical"
    region_width: float = 0.05
    region_threshold: float = 0.5
    empty_com: tuple[float, float] = (0.0, 0.0)
    pca_components: int = 5
    pca_size: tuple[int, int] = (32, 18)
    pca_max_frames: int = 10000

    def __post_init__(self) -> None:
        if self.reduce not in _REDUCED:
            raise DatasetError(f"camera reduce must be one of 1, 2, 4, 8, not {self.reduce}")
        if self.region_axis not in ("vertical", "horizontal"):
            raise DatasetError("camera region_axis must be 'vertical' or 'horizontal'")
        if self.regions < 1 or self.pca_components < 1:
            raise DatasetError("camera regions and pca_components must be at least 1")

    def as_dict(self) -> dict:
        d = asdict(self)
        d["hue_ranges"] = [list(r) for r in self.hue_ranges]
        d["empty_com"] = list(self.empty_com)
        d["pca_size"] = list(self.pca_size)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "CameraConfig":
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(d) - known)
        if unknown:
            raise DatasetError(f"unknown camera setting(s): {', '.join(unknown)}")
        d = dict(d)
        if "hue_ranges" in d:
            d["hue_ranges"] = tuple(tuple(int(v) for v in r) for r in d["hue_ranges"])
        for key in ("empty_com", "pca_size"):
            if key in d:
                d[key] = tuple(d[key])
        return cls(**d)

    def columns(self) -> list[tuple[str, str, str]]:
        """(name, unit, description) of each camera column, PCA last."""
        out = [
            ("camera_com_x", "px", "fruit blob centre of mass, x, full-resolution pixels"),
            ("camera_com_y", "px", "fruit blob centre of mass, y (down), full-resolution pixels"),
            ("camera_pixels", "px", "fruit blob area, full-resolution pixels"),
        ]
        line = "vertical" if self.region_axis == "vertical" else "horizontal"
        for i in range(self.regions):
            out.append(
                (f"camera_region_{i}", "1", f"fruit in box {i} along the {line} centre line (0/1)")
            )
        for i in range(self.pca_components):
            out.append((f"camera_pca_{i}", "1", f"principal component {i} of the shrunk frame"))
        return out

    @property
    def segment_width(self) -> int:
        """Columns of `segment()`: com x, com y, pixels, regions."""
        return 3 + self.regions


@dataclass
class FrameFeatures:
    """Per-trial frame results: one row per distinct frame, and each frame's row."""

    keys: list[bytes]
    segment: np.ndarray  # (distinct, segment_width) float32
    thumbs: np.ndarray  # (distinct, pca_size w*h*3) float32 in [0, 1]
    frame_row: np.ndarray  # (frames,) index into the distinct rows


@dataclass
class FrameCache:
    """Features of frames already seen, by the hash of their JPEG bytes."""

    config: CameraConfig
    limit: int = 20000
    _cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    hits: int = 0
    misses: int = 0

    def trial(self, jpegs: list[bytes]) -> FrameFeatures:
        keys: list[bytes] = []
        index: dict[bytes, int] = {}
        rows = np.empty(len(jpegs), dtype=np.int64)
        seg, thumbs = [], []
        for i, jpeg in enumerate(jpegs):
            key = hashlib.blake2b(jpeg, digest_size=16).digest()
            j = index.get(key)
            if j is None:
                cached = self._cache.get(key)
                if cached is None:
                    self.misses += 1
                    cached = frame_features(jpeg, self.config)
                    if len(self._cache) >= self.limit:
                        self._cache.clear()
                    self._cache[key] = cached
                else:
                    self.hits += 1
                j = index[key] = len(keys)
                keys.append(key)
                seg.append(cached[0])
                thumbs.append(cached[1])
            else:
                self.hits += 1
            rows[i] = j
        w, h = self.config.pca_size
        return FrameFeatures(
            keys,
            np.array(seg, dtype=np.float32).reshape(-1, self.config.segment_width),
            np.array(thumbs, dtype=np.float32).reshape(-1, w * h * 3),
            rows,
        )


def no_frame_segment(config: CameraConfig) -> np.ndarray:
    """(com x, com y, pixels, regions…) of a sample before the trial's first frame."""
    out = np.zeros(config.segment_width, dtype=np.float32)
    out[0], out[1] = config.empty_com
    return out


def decode(jpeg: bytes, config: CameraConfig) -> np.ndarray:
    img = cv2.imdecode(np.frombuffer(jpeg, np.uint8), _REDUCED[config.reduce])
    if img is None:
        raise DatasetError("a camera frame is not a readable JPEG")
    return img


def fruit_mask(img: np.ndarray, config: CameraConfig) -> np.ndarray:
    """Boolean mask of the fruit in a BGR image, by `config`'s HSV thresholds."""
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    mask = np.zeros(img.shape[:2], dtype=np.uint8)
    for lo, hi in config.hue_ranges:
        inside = cv2.inRange(hsv, (lo, config.min_saturation, config.min_value), (hi, 255, 255))
        cv2.bitwise_or(mask, inside, dst=mask)
    if config.largest_blob and mask.any():
        n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if n > 2:
            biggest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
            mask = (labels == biggest).astype(np.uint8)
    return mask > 0


def frame_features(jpeg: bytes, config: CameraConfig) -> tuple[np.ndarray, np.ndarray]:
    """(com x, com y, pixels, regions…) and the PCA thumbnail of one JPEG frame."""
    img = decode(jpeg, config)
    mask = fruit_mask(img, config)
    s = config.reduce
    out = np.empty(config.segment_width, dtype=np.float32)
    count = int(np.count_nonzero(mask))
    if count:
        ys, xs = np.nonzero(mask)
        # pixel centres, scaled back to the full-resolution image
        out[0] = (xs.mean() + 0.5) * s
        out[1] = (ys.mean() + 0.5) * s
    else:
        out[0], out[1] = config.empty_com
    out[2] = count * s * s
    out[3:] = regions(mask, config)
    w, h = config.pca_size
    thumb = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
    return out, thumb.ravel()


def regions(mask: np.ndarray, config: CameraConfig) -> np.ndarray:
    """1 for each centre-line box that is at least `region_threshold` fruit."""
    h, w = mask.shape
    n = config.regions
    out = np.zeros(n, dtype=np.float32)
    if config.region_axis == "vertical":
        half = max(1, int(round(config.region_width * w / 2)))
        band = mask[:, w // 2 - half : w // 2 + half]
        edges = np.linspace(0, h, n + 1).round().astype(int)
        boxes = [band[a:b] for a, b in zip(edges[:-1], edges[1:], strict=True)]
    else:
        half = max(1, int(round(config.region_width * h / 2)))
        band = mask[h // 2 - half : h // 2 + half, :]
        edges = np.linspace(0, w, n + 1).round().astype(int)
        boxes = [band[:, a:b] for a, b in zip(edges[:-1], edges[1:], strict=True)]
    for i, box in enumerate(boxes):
        out[i] = float(box.size > 0 and box.mean() >= config.region_threshold)
    return out


def fit_pca(thumbs: np.ndarray, config: CameraConfig, seed: int) -> dict:
    """Fit the frame PCA on training thumbnails; the model as plain lists (for JSON)."""
    if len(thumbs) < config.pca_components:
        raise DatasetError(
            f"PCA needs at least {config.pca_components} training frames, got {len(thumbs)}"
        )
    if len(thumbs) > config.pca_max_frames:
        pick = np.random.default_rng(seed).choice(len(thumbs), config.pca_max_frames, replace=False)
        thumbs = thumbs[np.sort(pick)]
    from sklearn.decomposition import PCA  # here: workers that only extract never need it
    from threadpoolctl import threadpool_limits

    # randomized SVD with a fixed seed: the same frames give the same components, and five
    # components of thousands of frames take a second instead of a full SVD's minutes
    # one BLAS thread: results that do not depend on the thread count, and no threads
    # spinning against the build's worker processes on a small machine (20x slower)
    with threadpool_limits(1):
        pca = PCA(n_components=config.pca_components, svd_solver="randomized", random_state=seed)
        pca.fit(thumbs.astype(np.float32))
    return {
        "input": f"frame shrunk to {config.pca_size[0]}x{config.pca_size[1]} BGR, /255",
        "fit_frames": int(len(thumbs)),
        "mean": [float(v) for v in pca.mean_],
        "components": [[float(v) for v in row] for row in pca.components_],
        "explained_variance_ratio": [float(v) for v in pca.explained_variance_ratio_],
    }


def apply_pca(thumbs: np.ndarray, model: dict) -> np.ndarray:
    """Project thumbnails with a model from `fit_pca` (or a manifest)."""
    from threadpoolctl import threadpool_limits

    mean = np.asarray(model["mean"], dtype=np.float64)
    components = np.asarray(model["components"], dtype=np.float64)
    with threadpool_limits(1):
        return ((thumbs.astype(np.float64) - mean) @ components.T).astype(np.float32)
