"""The realistic camera's frames: a lab scene seen through a small USB endoscope.

A frame is rendered straight into the YUV 4:2:0 planes the camera's JPEG encoder takes,
from a `Shot` that the world's thread fills at the frame's time (where the fruit is, how
it is turned, the fingers, a leaf, the exposure). What makes segmentation as imperfect as
on a real image:

- lighting that differs per session (level, colour temperature, where the highlight sits)
  and a background with clutter of the session's own (some of it red-brown or orange);
- ripe-red to orange tomatoes, shaded, with a specular highlight and a green calyx that
  turns into view as the fruit rotates; a non-round outline (`ellipticity`);
- the fingers occluding the fruit's sides as they close; leaves on a plant;
- auto-exposure that steps its gain towards a target brightness, white balance that
  drifts towards grey over a second, motion blur over the exposure time;
- sensor noise: read noise plus shot noise at the frame's gain, fresh on every frame.
"""

import math
import threading
from dataclasses import dataclass
from typing import Any, cast

import cv2
import numpy as np

FOCAL_PX_AT_720 = 620.0
SEAT_DISTANCE_MM = 42.0
CAMERA_DROP_MM = 11.0
NOISE_PAD = 32
FINGER_LUMA = 125.0  # the fingers' grey at unit gain: lit, close to the lens


@dataclass(frozen=True)
class Shot:
    """What one frame sees, captured on the world's thread."""

    index: int
    fruit: tuple | None  # (cx px, cy px, rx px, ry px, angle deg, hue, sat, albedo, calyx)
    blur_px: tuple[float, float]
    closing: float
    leaf: tuple | None  # (cx, cy, rx, ry, angle)
    gain: float
    wb: tuple[float, float]
    noise_sigma: float


def _bgr_to_yuv(bgr) -> tuple[float, float, float]:
    b, g, r = bgr
    y = 0.299 * r + 0.587 * g + 0.114 * b
    return y, 128 + 0.564 * (b - y), 128 + 0.713 * (r - y)


def _hsv_to_bgr(h: float, s: float, v: float) -> tuple[float, float, float]:
    px = np.array([[[int(h) % 180, int(min(255, s)), int(min(255, v))]]], dtype=np.uint8)
    b, g, r = cv2.cvtColor(px, cv2.COLOR_HSV2BGR)[0, 0]
    return float(b), float(g), float(r)


def noise_width(shot: Shot) -> int:
    """The width (DN) of the frame's uniform sensor noise: σ = width / √12."""
    return max(1, int(round(shot.noise_sigma * math.sqrt(12))))


def base_key(shot: Shot) -> tuple:
    """What the frame's view without the fruit and the leaf depends on: the gain step,
    the fingers' closing, the noise's width and the white balance."""
    return (int(round(shot.gain * 200)), int(round(shot.closing * 50)), noise_width(shot), shot.wb)


def yuv_to_bgr(y: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """JPEG's full-range YCbCr 4:2:0 planes as BGR pixels (chroma repeated per 2×2), so
    that an encoder's own conversion and 2×2 averaging give the planes back."""
    h, w = y.shape
    cr = cv2.resize(v, (w, h), interpolation=cv2.INTER_NEAREST)
    cb = cv2.resize(u, (w, h), interpolation=cv2.INTER_NEAREST)
    return cv2.cvtColor(cv2.merge((y, cr, cb)), cv2.COLOR_YCrCb2BGR)


class SceneRenderer:
    """Renders `Shot`s of one session's lab into YUV planes (thread-safe per call)."""

    def __init__(self, width: int, height: int, session: np.random.Generator, parts, light):
        self.w, self.h = width, height
        self.scale = height / 720.0
        level, kelvin, direction = light
        # the illuminant's colour: warm light lifts red and drops blue (rough, per session)
        warm = (5500.0 - kelvin) / 2500.0
        self.tint = np.array([1.0 - 0.18 * warm, 1.0, 1.0 + 0.15 * warm]) * level
        self.highlight = direction
        bg = self._background(session, parts)
        yuv = cv2.cvtColor(bg, cv2.COLOR_BGR2YUV_I420)
        self.bg_y = yuv[:height].astype(np.float32)
        self.bg_u = yuv[height : height + height // 4].reshape(height // 2, width // 2)
        self.bg_v = yuv[height + height // 4 :].reshape(height // 2, width // 2)
        self._bases: dict[tuple, tuple] = {}
        self._noise: dict[int, list[np.ndarray]] = {}
        self._lock = threading.Lock()
        # temporal noise: one fresh field of standard normals per frame would cost more
        # than the whole frame; instead a bank of independent fields is offset and
        # scaled per frame by the frame's own random draw
        self.noise_bank = [
            session.integers(0, 255, (height + NOISE_PAD, width + NOISE_PAD), dtype=np.uint8)
            for _ in range(4)
        ]

    def __getstate__(self) -> dict:
        # for the render process: the planes and the noise bank, not the caches or lock
        fields = self.__dict__.copy()
        del fields["_lock"]
        fields["_bases"], fields["_noise"] = {}, {}
        return fields

    def __setstate__(self, fields: dict) -> None:
        self.__dict__.update(fields)
        self._lock = threading.Lock()

    def _background(self, rng: np.random.Generator, parts) -> np.ndarray:
        w, h = self.w, self.h
        column = np.linspace(85, 35, h, dtype=np.float32)[:, None]
        img: np.ndarray = np.repeat(column, w, axis=1)
        img = np.stack([img * 1.05, img, img * 0.92], axis=2)
        # the stand and the session's clutter: boxes and blobs, some red-brown
        cv2.rectangle(img, (int(w * 0.45), 0), (int(w * 0.55), int(h * 0.3)), (55, 58, 60), -1)
        for _ in range(int(rng.integers(2, 8))):
            colour = (
                (
                    float(rng.uniform(20, 60)),
                    float(rng.uniform(40, 90)),
                    float(rng.uniform(90, 170)),
                )
                if rng.random() < 0.35
                else tuple(float(c) for c in rng.uniform(25, 130, 3))
            )
            x, y = int(rng.uniform(0, w)), int(rng.uniform(0, h * 0.45))
            if rng.random() < 0.5:
                cv2.rectangle(
                    img,
                    (x, y),
                    (x + int(rng.uniform(40, 220)), y + int(rng.uniform(20, 120))),
                    colour,
                    -1,
                )
            else:
                cv2.ellipse(
                    img,
                    (x, y),
                    (int(rng.uniform(15, 90)), int(rng.uniform(10, 60))),
                    float(rng.uniform(0, 180)),
                    0,
                    360,
                    colour,
                    -1,
                )
        img = cv2.GaussianBlur(img, (0, 0), 9)  # out of focus beyond the fingers
        # the lens's vignetting (per camera)
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2
        vignette = 1.0 - float(parts.uniform(0.15, 0.35)) * r2 / 2
        img *= vignette[:, :, None] * self.tint[None, None, :]
        return np.clip(img, 0, 255).astype(np.uint8)

    def _base(self, shot: Shot):
        """The background at this gain with the fingers at this closing, lowered by half
        the noise's width (the noise is added on top), and the fingers' mask; the U and
        V planes at this white balance. Kept per (gain step, closing, noise, balance)."""
        key = base_key(shot)
        with self._lock:
            hit = self._bases.get(key)
        if hit is not None:
            return hit
        w, h, g = self.w, self.h, key[0] / 200.0
        closing, amp = key[1] / 50.0, key[2]
        # one saturating pass, rounded (numpy's clip and cast took four times as long,
        # and a closing's every frame is a new view)
        y = cv2.addWeighted(self.bg_y, g, self.bg_y, 0.0, -(amp // 2), dtype=cv2.CV_8U)
        du, dv = shot.wb
        # OpenCV takes a number as a Scalar here; its stubs type that argument as an array
        u = cv2.add(self.bg_u, du) if du >= 0 else cv2.subtract(self.bg_u, cast(Any, -du))
        v = cv2.add(self.bg_v, dv) if dv >= 0 else cv2.subtract(self.bg_v, cast(Any, -dv))
        mask = np.zeros((h, w), np.uint8)
        # the fingers, in front of everything: they occlude the fruit's sides as they close
        gap = int((330 - 90 * closing) * w / 1280)
        cx = w // 2
        for side in (-1, 1):
            inner = cx + side * gap
            outer = 0 if side < 0 else w
            pts = np.array(
                [[outer, 0], [inner, int(0.15 * h)], [inner + side * 40, h], [outer, h]], np.int32
            )
            cv2.fillPoly(y, [pts], max(0.0, min(255.0, 0.8 * FINGER_LUMA * g) - amp // 2))
            cv2.fillPoly(
                y, [pts + [side * 8, 0]], max(0.0, min(255.0, 1.2 * FINGER_LUMA * g) - amp // 2)
            )
            cv2.fillPoly(mask, [pts], 255)
            half = pts // 2
            cv2.fillPoly(u, [half], 126)
            cv2.fillPoly(v, [half], 128)
        hit = (y, u, v, mask)
        with self._lock:
            if len(self._bases) > 256:
                self._bases.clear()
            self._bases[key] = hit
        return hit

    def drawn_box(self, shot: Shot) -> tuple[int, int, int, int] | None:
        """The pixel box (x0, y0, x1, y1) the fruit and the leaf are drawn in, or None
        when the frame is only the background, the fingers and the noise."""
        boxes = []
        if shot.fruit is not None:
            boxes.append(self._fruit_box(shot, shot.fruit))
        if shot.leaf is not None:
            boxes.append((0, 0, self.w, self.h))
        if not boxes:
            return None
        x0 = min(b[0] for b in boxes)
        y0 = min(b[1] for b in boxes)
        x1 = max(b[2] for b in boxes)
        y1 = max(b[3] for b in boxes)
        return (x0, y0, x1, y1) if x1 - x0 >= 4 and y1 - y0 >= 4 else None

    def render(self, shot: Shot, rng: np.random.Generator, only=None) -> tuple:
        """The Y, U, V planes of `shot` and its `drawn_box`; `rng` is this frame's own
        draw. With `only` (a pixel box holding the drawn box) the planes are rendered
        inside that box alone; the rest of them is undefined."""
        w, h = self.w, self.h
        # sensor noise at this frame's gain: uniform, zero-mean, from a shifted bank field
        amp = noise_width(shot)
        base_y, base_u, base_v, fingers = self._base(shot)
        bank = self._noise_at(amp)
        field = bank[int(rng.integers(0, len(bank)))]
        oy, ox = (int(v_) for v_ in rng.integers(0, NOISE_PAD, 2))
        noise = field[oy : oy + h, ox : ox + w]
        if only is None:
            y = cv2.add(base_y, noise)
            u, v = base_u.copy(), base_v.copy()
        else:
            # only the box is encoded: the planes' other pixels are never copied
            y, u, v = np.empty_like(base_y), np.empty_like(base_u), np.empty_like(base_v)
            a0, b0, a1, b1 = only
            cv2.add(base_y[b0:b1, a0:a1], noise[b0:b1, a0:a1], dst=y[b0:b1, a0:a1])
            half = np.s_[b0 // 2 : b1 // 2, a0 // 2 : a1 // 2]
            u[half], v[half] = base_u[half], base_v[half]
        g = shot.gain
        drawn = self.drawn_box(shot)
        if drawn is not None:
            x0, y0, x1, y1 = drawn
            saved = y[y0:y1, x0:x1].copy()
            # draw on the noiseless view, then give the box the frame's noise once
            y[y0:y1, x0:x1] = cv2.add(base_y[y0:y1, x0:x1], cast(Any, amp // 2))
            if shot.fruit is not None:
                self._fruit(y, u, v, shot, shot.fruit, g)
            if shot.leaf is not None:
                self._leaf(y, u, v, shot.leaf, g)
            # the drawn things get this frame's noise too; the fingers stay in front
            roi = y[y0:y1, x0:x1]
            cv2.add(roi, noise[y0:y1, x0:x1], dst=roi)
            cv2.subtract(roi, cast(Any, amp // 2), dst=roi)  # a Scalar, as above
            cv2.copyTo(saved, fingers[y0:y1, x0:x1], roi)
            cu, cv_ = (
                base_u[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2],
                base_v[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2],
            )
            m2 = fingers[y0:y1:2, x0:x1:2][: cu.shape[0], : cu.shape[1]]
            cv2.copyTo(cu, m2, u[y0 // 2 : y0 // 2 + m2.shape[0], x0 // 2 : x0 // 2 + m2.shape[1]])
            cv2.copyTo(cv_, m2, v[y0 // 2 : y0 // 2 + m2.shape[0], x0 // 2 : x0 // 2 + m2.shape[1]])
        return y, u, v, drawn

    def _fruit_box(self, shot: Shot, fruit: tuple) -> tuple[int, int, int, int]:
        cx, cy, rx, ry = fruit[:4]
        bx, by = shot.blur_px
        x0 = max(0, int(cx - rx - abs(bx) - 6)) & ~1
        y0 = max(0, int(cy - ry - abs(by) - 6)) & ~1
        x1 = min(self.w, int(cx + rx + abs(bx) + 8)) & ~1
        y1 = min(self.h, int(cy + ry + abs(by) + 8)) & ~1
        return x0, y0, x1, y1

    def _leaf(self, y, u, v, leaf, g: float) -> None:
        cx, cy, rx, ry, ang = leaf
        yy, uu, vv = _bgr_to_yuv((40 * g, 120 * g, 60 * g))
        cv2.ellipse(y, (int(cx), int(cy)), (int(rx), int(ry)), ang, 0, 360, yy, -1)
        c2, a2 = (int(cx) // 2, int(cy) // 2), (int(rx) // 2, int(ry) // 2)
        cv2.ellipse(u, c2, a2, ang, 0, 360, uu, -1)
        cv2.ellipse(v, c2, a2, ang, 0, 360, vv, -1)

    def _noise_at(self, amp: int) -> list[np.ndarray]:
        """The bank's fields scaled to uniform noise of width `amp` (σ = amp/√12)."""
        with self._lock:
            bank = self._noise.get(amp)
            if bank is None:
                bank = [cv2.multiply(f, amp / 255.0, dtype=cv2.CV_8U) for f in self.noise_bank]
                self._noise[amp] = bank
            return bank

    def _fruit(self, y, u, v, shot: Shot, fruit: tuple, g: float) -> None:
        cx, cy, rx, ry, ang, hue, sat, albedo, calyx = fruit
        body = _bgr_to_yuv(_hsv_to_bgr(hue, sat, 255 * albedo * g * 0.8))
        lit = _bgr_to_yuv(_hsv_to_bgr(hue, sat * 0.9, 255 * min(1.0, albedo * g * 1.05)))
        centre = (int(cx), int(cy))
        axes = (max(1, int(rx)), max(1, int(ry)))
        half_c, half_a = (
            (centre[0] // 2, centre[1] // 2),
            (max(1, axes[0] // 2), max(1, axes[1] // 2)),
        )
        aa = cv2.LINE_AA
        cv2.ellipse(y, centre, axes, ang, 0, 360, int(body[0]), -1, aa)
        cv2.ellipse(u, half_c, half_a, ang, 0, 360, int(body[1]), -1, aa)
        cv2.ellipse(v, half_c, half_a, ang, 0, 360, int(body[2]), -1, aa)
        off = int(self.highlight * rx * 0.4)
        lit_c = (centre[0] + off, centre[1] - axes[1] // 6)
        lit_a = (int(axes[0] * 0.78), int(axes[1] * 0.78))
        cv2.ellipse(y, lit_c, lit_a, ang, 0, 360, int(lit[0]), -1, aa)
        cv2.ellipse(
            u,
            (lit_c[0] // 2, lit_c[1] // 2),
            (lit_a[0] // 2, lit_a[1] // 2),
            ang,
            0,
            360,
            int(lit[1]),
            -1,
        )
        cv2.ellipse(
            v,
            (lit_c[0] // 2, lit_c[1] // 2),
            (lit_a[0] // 2, lit_a[1] // 2),
            ang,
            0,
            360,
            int(lit[2]),
            -1,
        )
        cv2.circle(
            y,
            (centre[0] + 2 * off - axes[0] // 4, centre[1] - axes[1] // 3),
            max(2, axes[0] // 7),
            min(255, int(230 * g)),
            -1,
            aa,
        )
        if calyx is not None:
            kx, ky, kvis = calyx
            kc, ka = (
                (int(kx), int(ky)),
                (max(2, int(axes[0] * 0.22)), max(2, int(axes[1] * 0.1 * kvis + 1))),
            )
            green = _bgr_to_yuv((40 * g, 110 * g, 50 * g))
            cv2.ellipse(y, kc, ka, 0, 0, 360, int(green[0]), -1)
            cv2.ellipse(
                u,
                (kc[0] // 2, kc[1] // 2),
                (max(1, ka[0] // 2), max(1, ka[1] // 2)),
                0,
                0,
                360,
                int(green[1]),
                -1,
            )
            cv2.ellipse(
                v,
                (kc[0] // 2, kc[1] // 2),
                (max(1, ka[0] // 2), max(1, ka[1] // 2)),
                0,
                0,
                360,
                int(green[2]),
                -1,
            )
        bx, by = shot.blur_px
        if abs(bx) + abs(by) >= 2:
            # motion blur over the exposure: the fruit smears along its image velocity
            x0 = max(0, int(cx - rx - abs(bx) - 4)) & ~1
            y0 = max(0, int(cy - ry - abs(by) - 4)) & ~1
            x1 = min(self.w, int(cx + rx + abs(bx) + 6)) & ~1
            y1 = min(self.h, int(cy + ry + abs(by) + 6)) & ~1
            if x1 - x0 >= 4 and y1 - y0 >= 4:
                k = (max(1, int(abs(bx))), max(1, int(abs(by))))
                y[y0:y1, x0:x1] = cv2.blur(y[y0:y1, x0:x1], k)
                kh = (max(1, k[0] // 2), max(1, k[1] // 2))
                u[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2] = cv2.blur(
                    u[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2], kh
                )
                v[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2] = cv2.blur(
                    v[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2], kh
                )
