"""The realistic world's camera: what the endoscope sees each frame, and its pipeline.

On the world's thread each frame fills a `scene.Shot` from the physical scene: the
fruit's position relative to the camera (a pinhole projection), its turn and outline,
the fingers' closing, a leaf on a plant, and the camera's own control loops (auto-
exposure in gain steps, grey-world white balance with a lag, the exposure time that sets
motion blur and noise). Rendering and JPEG encoding run in a process of their own
(`camera_frames`), so they use the machine's other core without holding the world's
GIL; frames are published in order, a few frames behind capture, stamped as the real
driver would stamp them.

A frame is a JPEG of restart segments (`jpeg_segments`), and only the segments the fruit
or a leaf is drawn in are rendered and encoded afresh each frame: the rest of the view
(background, fingers, vignetting, at this gain, closing step, noise and white balance)
comes from one of `BANK_FRAMES` frames of that view without the fruit, each encoded with
its own noise when the view was first seen, drawn per segment for every frame. A scene
that holds still (the same Shot, bar its index) is composed the same way from its own
first frames. So every frame carries sensor noise and no two are alike, at the cost of
encoding about a fifth of a frame, or none of it, instead of all of it.
"""

import dataclasses
import math
from collections import deque

import numpy as np

from rig.samples import CameraFrame
from rig.sim.twins.camera_frames import (
    CHANGED,
    COMPOSED,
    PLAIN,
    WHOLE,
    FrameMaker,
    FrameProcess,
    FrameThreads,
)
from rig.sim.twins.latency import CameraDelays
from rig.sim.twins.scene import (
    CAMERA_DROP_MM,
    FINGER_LUMA,
    FOCAL_PX_AT_720,
    SEAT_DISTANCE_MM,
    SceneRenderer,
    Shot,
    base_key,
)

# whole frames encoded per view (gain step, closing, noise width, white balance), from
# whose segments the unchanging part of every later frame of that view is drawn
BANK_FRAMES = 4
BANK_VIEWS = 64  # views kept; the oldest goes first
BANK_SCENES = 128  # scenes (a view with the fruit and leaf where they are) kept
# how far the camera's control loops catch up over frames nobody recorded: many of the
# white balance's time constants, so they have settled
UNRECORDED_CATCH_UP_S = 10


class Banks:
    """Bank frames (their ids) by key, a view's or a scene's; past `limit` keys the oldest
    is dropped. A frame two banks hold (a view's bank frame is its scene's too) is
    forgotten, by `forget`, once neither does."""

    def __init__(self, limit: int, holders: dict[int, int], forget) -> None:
        self.limit = limit
        self._banks: dict = {}
        self._holders = holders  # frame id -> banks holding it, shared by the two kinds
        self._forget = forget

    def get(self, key) -> list[int]:
        """The frames of `key`'s bank, made empty if new."""
        bank = self._banks.get(key)
        if bank is None:
            if len(self._banks) >= self.limit:
                gone = []
                for frame in self._banks.pop(next(iter(self._banks))):
                    self._holders[frame] -= 1
                    if not self._holders[frame]:
                        del self._holders[frame]
                        gone.append(frame)
                self._forget(gone)
            bank = self._banks[key] = []
        return bank

    def add(self, bank: list[int], frame: int) -> None:
        bank.append(frame)
        self._holders[frame] = self._holders.get(frame, 0) + 1


class RealisticCameraPipeline:
    """Shots on the world's thread, frames from the render process, in order."""

    def __init__(self, camera, world) -> None:
        sim = world.config.sim
        c = sim.camera
        self.camera, self.world, self.cfg = camera, world, c
        parts = np.random.default_rng([sim.rig_seed, 13])
        session = np.random.default_rng([world.seed, 6_000_001])
        env = world.environment
        self.renderer = SceneRenderer(
            camera.width,
            camera.height,
            session,
            parts,
            (env.light_level, env.colour_temperature_k, env.light_direction),
        )
        self.stamps = CameraDelays(c, parts, world.seed)
        self.read_noise = float(parts.uniform(*c.read_noise_dn))
        self.shot_noise = float(parts.uniform(*c.shot_noise_dn_per_dn))
        self.target = float(session.uniform(*c.ae_target))
        self.gain = 1.0
        self.wb = [0.0, 0.0]
        self.bg_luma = float(self.renderer.bg_y.mean())
        self.bg_chroma = (
            float(self.renderer.bg_u.mean()) - 128,
            float(self.renderer.bg_v.mean()) - 128,
        )
        self._last_centre: tuple[float, float] | None = None
        # frames since the last one anybody recorded: the camera streams before the
        # session's first trial too, so its loops have settled on the first view
        self._unrecorded_frames = UNRECORDED_CATCH_UP_S * int(camera.rate_hz)
        # the bank frames of each view and each scene, decided on the world's thread (so
        # the same seed gives the same bytes wherever and however the frames are made)
        holders: dict[int, int] = {}
        self._views = Banks(BANK_VIEWS, holders, self._forget)
        self._scenes = Banks(BANK_SCENES, holders, self._forget)
        self._last_view: tuple | None = None
        # frames by how they were made (for bench/bench_sim.py): composed from a bank
        # only, the fruit's segments encoded on a bank, whole (a bank frame), in one piece
        self.frames = dict.fromkeys((COMPOSED, CHANGED, WHOLE, PLAIN), 0)
        self._pending: deque = deque()
        self._maker: FrameProcess | FrameThreads | None = None
        self._index = 0

    # --- lifecycle -------------------------------------------------------------------

    def start(self) -> FrameProcess | FrameThreads:
        """Where the frames are made, started if it is not running."""
        if self._maker is None:
            maker = FrameMaker(
                self.renderer, self.camera.width, self.camera.height, self.camera.quality
            )
            if self.cfg.render_process:
                self._maker = FrameProcess(maker)
            else:
                self._maker = FrameThreads(maker, self.cfg.render_threads)
        return self._maker

    def stop(self) -> None:
        self._abandon()
        if self._maker is not None:
            self._maker.close()
            self._maker = None
            holders: dict[int, int] = {}  # the frames went with the maker
            self._views = Banks(BANK_VIEWS, holders, self._forget)
            self._scenes = Banks(BANK_SCENES, holders, self._forget)

    def _abandon(self) -> None:
        """Frames asked for and not published: nobody will see them."""
        for _, future in self._pending:
            future.cancel()
        self._pending.clear()

    def _forget(self, frames: list[int]) -> None:
        if self._maker is not None:
            self._maker.forget(frames)

    # --- per frame -------------------------------------------------------------------

    def emit(self, t_ns: int, subscribed: bool) -> None:
        if not subscribed:
            self._abandon()
            self._last_centre = None
            self._unrecorded_frames += 1
            return
        maker = self.start()
        shot = self._shot(self._unrecorded_frames)
        self._unrecorded_frames = 0
        seed = (self.world.seed, self.world.trial_index, shot.index)
        # a scene (everything the frame draws, bar its noise) seen BANK_FRAMES times is
        # composed from those frames' segments; a new one encodes where the fruit and the
        # leaf are, on a bank of its view; a new view encodes the whole frame
        # (a view that has just changed, as while the fingers close, is likely not to be
        # seen again: it is encoded in one piece, the cheapest way, and not banked)
        scene = dataclasses.replace(shot, index=0)
        view = base_key(shot)
        settled, self._last_view = view == self._last_view, view
        frames = self._scenes.get(scene)
        if len(frames) >= BANK_FRAMES:
            kind, bank = COMPOSED, tuple(frames)
        else:
            views = self._views.get(view)
            if len(views) >= BANK_FRAMES:
                kind, bank = CHANGED, tuple(views)
            else:
                kind, bank = (WHOLE if settled else PLAIN), ()
        keep = kind in (CHANGED, WHOLE)
        frame, future = maker.submit(kind, shot, seed, bank, keep)
        if kind == WHOLE:
            self._views.add(views, frame)
        if keep:
            self._scenes.add(frames, frame)
        self.frames[kind] += 1
        self._pending.append((t_ns, future))
        while len(self._pending) > self.cfg.pipeline_frames:
            t0, future = self._pending.popleft()
            image = CameraFrame(
                jpeg=future.result(), width=self.camera.width, height=self.camera.height
            )
            log_ns, publish_ns = self.stamps(t0)
            self.camera._publish_stamped(log_ns, publish_ns, image)

    def _adapt(self, closing: float, frac: float, fruit_luma: float, fruit_chroma) -> None:
        """One frame of the camera's control loops on a view with the fingers at
        `closing` and the fruit (its luma and chroma) covering `frac` of it."""
        # auto-exposure: step the gain towards the target brightness of the whole view,
        # the fingers in front (most of it) included
        fingers = min(0.8, (640 - (330 - 90 * closing)) / 640 * 0.92)
        frac = min(frac, 1.0 - fingers)
        mean = self.gain * (
            self.bg_luma * (1 - frac - fingers) + FINGER_LUMA * fingers + fruit_luma * frac
        )
        want = self.gain * (self.target / max(mean, 1.0)) ** self.cfg.ae_rate
        if abs(math.log(want / self.gain)) > self.cfg.ae_step:
            self.gain = min(4.0, max(0.3, want))
        # grey-world white balance, towards cancelling the scene's mean chroma
        k = 1.0 - math.exp(-1.0 / (self.camera.rate_hz * self.cfg.awb_time_constant_s))
        for i in range(2):
            scene = self.bg_chroma[i] * (1 - frac) + fruit_chroma[i] * frac
            self.wb[i] += (-0.5 * scene - self.wb[i]) * k

    def _shot(self, unrecorded_frames: int = 0) -> Shot:
        """This frame's Shot, after the control loops have caught up with the
        `unrecorded_frames` frames before it that nobody recorded."""
        w, cam = self.world, self.camera
        width, height = cam.width, cam.height
        f = FOCAL_PX_AT_720 * height / 720.0
        g = w.grasp
        fruit, leaf, frac, fruit_luma, fruit_chroma = None, None, 0.0, 0.0, (0.0, 0.0)
        blur = (0.0, 0.0)
        exposure_s = (
            min(self.cfg.exposure_ms[1], max(self.cfg.exposure_ms[0], 12.0 * self.gain)) / 1000
        )
        if g is not None:
            sp = g.specimen
            gx, gy, gz = w._pos
            fx, fy, fz = g.world_position(w._pos)
            distance = SEAT_DISTANCE_MM + (fx - gx)
            if distance > 8.0:
                cx = width / 2 + f * (fy - gy) / distance
                cy = height / 2 + f * (CAMERA_DROP_MM - (fz - gz)) / distance
                r = f * sp.radius_mm / distance
                ry = r * (1.0 - sp.ellipticity * math.cos(2.0 * g.psi))
                if -r < cx < width + r and -r < cy < height + r:
                    cos_psi = math.cos(g.psi)
                    calyx = None
                    if cos_psi < 0.25:
                        calyx = (cx, cy - ry * math.sin(g.psi), min(1.0, (0.25 - cos_psi) / 0.8))
                    fruit = (cx, cy, r, ry, 0.0, sp.hue, sp.saturation, sp.albedo, calyx)
                    frac = min(1.0, math.pi * r * ry / (width * height))
                    fruit_luma = 255 * sp.albedo * 0.8 * 0.45
                    fruit_chroma = (-25.0, 60.0)
                    if self._last_centre is not None:
                        per_frame = 1.0 / cam.rate_hz
                        share = exposure_s / per_frame
                        blur = (
                            (cx - self._last_centre[0]) * share,
                            (cy - self._last_centre[1]) * share,
                        )
                    self._last_centre = (cx, cy)
            if sp.leaf_in_camera and g.truss is not None:
                sway = g.truss.position[1] - g.truss.rest[1]
                leaf = (
                    width * (0.2 + 0.6 * sp.leaf_position) + 4.0 * sway,
                    height * (0.25 + 0.2 * sp.leaf_position),
                    240 * height / 720,
                    110 * height / 720,
                    25.0 + 30 * sp.leaf_position,
                )
        if fruit is None:
            self._last_centre = None
        closing = min(1.0, sum(w.hand.phi) / 2 / 0.16)
        # nobody records between trials, but a real camera's exposure and white balance
        # go on adapting: they catch up here over the frames nobody recorded (at most
        # UNRECORDED_CATCH_UP_S of them), as if the view had been this one, the next
        # fruit seated, all along; without it a trial opened on the last one's final
        # balance (after a failed grasp, that of the view without the fruit)
        for _ in range(1 + min(unrecorded_frames, UNRECORDED_CATCH_UP_S * int(cam.rate_hz))):
            self._adapt(closing, frac, fruit_luma, fruit_chroma)
        sigma = math.sqrt(self.read_noise**2 + self.shot_noise * self.target) * math.sqrt(
            max(1.0, self.gain)
        )
        self._index += 1
        # to what the renderer resolves (whole pixels, its closing step), so that a scene
        # that holds still is the same Shot, bar its index, frame after frame
        if fruit is not None:
            cx, cy, r, ry, ang, hue, sat, albedo, calyx = fruit
            if calyx is not None:
                calyx = (round(calyx[0]), round(calyx[1]), round(calyx[2], 2))
            fruit = (round(cx), round(cy), round(r), round(ry), ang, hue, sat, albedo, calyx)
        if leaf is not None:
            leaf = (round(leaf[0]), round(leaf[1]), round(leaf[2]), round(leaf[3]), leaf[4])
        return Shot(
            self._index,
            fruit,
            (round(blur[0]), round(blur[1])),
            round(closing * 50) / 50,
            leaf,
            self.gain,
            (int(round(self.wb[0])), int(round(self.wb[1]))),
            sigma,
        )
