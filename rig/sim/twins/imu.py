"""Three MPU6050s (left finger, right finger, body) as the realistic world's board reads
them: the mechanics of `rig.sim.physics.gripper`, through each part's imperfections.

Each part has a zero-g offset, a sensitivity error and cross-axis terms within its data
sheet's tolerances, a mounting tilt, and offsets that move with the board's temperature;
all belong to the rig (its `[sim] rig_seed`), not to the session. The part's 44 Hz
digital low-pass runs at its internal 1 kHz on the mechanical signals; its noise is the
data sheet's density over that bandwidth. Outputs are i16 counts at ±4 g / ±500 °/s.
"""

import math

import numpy as np

from rig import units
from rig.config_sim import ImuConfig

# an equivalent noise bandwidth of a first-order low-pass is π/2 of its corner
_ENBW = math.pi / 2
NOISE_BLOCK = 256


def _rotation(rx: float, ry: float, rz: float) -> np.ndarray:
    cx, sx, cy, sy, cz, sz = (f(a) for a in (rx, ry, rz) for f in (math.cos, math.sin))
    return (
        np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
        @ np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
        @ np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    )


class ImuParts:
    """The three parts' fixed imperfections, drawn from the rig's seed."""

    def __init__(self, cfg: ImuConfig, rng: np.random.Generator) -> None:
        lsb_g, lsb_dps = units.ACCEL_LSB_PER_G, units.GYRO_LSB_PER_DPS
        tol = np.array(cfg.accel_offset_mg) / 1000.0 * lsb_g
        self.accel_offset = rng.uniform(-1, 1, (3, 3)) * tol
        self.accel_tempco = (
            rng.uniform(-1, 1, (3, 3)) * np.array(cfg.accel_offset_tempco_mg_per_c) / 1000 * lsb_g
        )
        self.gyro_offset = rng.uniform(-1, 1, (3, 3)) * cfg.gyro_offset_dps * lsb_dps
        self.gyro_tempco = rng.normal(0, cfg.gyro_offset_tempco_dps_per_c, (3, 3)) * lsb_dps
        tilt = math.radians(cfg.mount_tilt_deg)
        self.accel_matrix = np.empty((3, 3, 3))
        self.gyro_matrix = np.empty((3, 3, 3))
        for i in range(3):
            rot = _rotation(*rng.uniform(-tilt, tilt, 3))
            a = np.diag(1 + rng.uniform(-1, 1, 3) * cfg.accel_scale_tolerance)
            a += (1 - np.eye(3)) * rng.uniform(-1, 1, (3, 3)) * cfg.accel_cross_axis
            gm = np.diag(1 + rng.uniform(-1, 1, 3) * cfg.gyro_scale_tolerance)
            gm += (1 - np.eye(3)) * rng.uniform(-1, 1, (3, 3)) * cfg.accel_cross_axis
            self.accel_matrix[i] = a @ rot * (lsb_g / units.GRAVITY_M_S2)
            self.gyro_matrix[i] = gm @ rot * (math.degrees(1.0) * lsb_dps)
        self.accel_noise = (
            cfg.accel_noise_ug_per_rthz * 1e-6 * math.sqrt(_ENBW * cfg.dlpf_hz) * lsb_g
        )
        self.gyro_noise = cfg.gyro_noise_dps_per_rthz * math.sqrt(_ENBW * cfg.dlpf_hz) * lsb_dps
        self.reference_c = 25.0  # the data sheet's offsets hold at 25 °C
        # one 18 x 18 map from the three parts' physical inputs to their counts
        self.matrix = np.zeros((18, 18))
        for i in range(3):
            lo, mid = 6 * i, 6 * i + 3
            self.matrix[lo:mid, lo:mid] = self.accel_matrix[i]
            self.matrix[mid : mid + 3, mid : mid + 3] = self.gyro_matrix[i]

    def offsets(self, temperature_c: float) -> np.ndarray:
        """Offsets [3][6] in counts at `temperature_c`."""
        dt = temperature_c - self.reference_c
        return np.concatenate(
            [self.accel_offset + self.accel_tempco * dt, self.gyro_offset + self.gyro_tempco * dt],
            axis=1,
        )


class ImuSampler:
    """The low-pass inside each part and its 150 Hz reading by the board."""

    # filtered channels: body accel x y z (m/s²), finger 0/1 tangential accel (m/s²),
    # finger 0/1 bending rate, finger 0/1 closing rate (rad/s)
    N = 12  # and the tool's wobble, x y z (rad/s)

    def __init__(self, world, parts: ImuParts, cfg: ImuConfig) -> None:
        self.world = world
        self.parts = parts
        self.radius_m = world.config.sim.fingers.imu_radius_mm / 1000.0
        # the part's low-pass, run at the rate the world's hand mechanics advance (500 Hz)
        self.alpha = 1.0 - math.exp(-2 * math.pi * cfg.dlpf_hz / 500.0)
        self.filtered = [0.0] * self.N
        self._noise = np.empty((0, 18))
        self._rng: np.random.Generator | None = None
        self._trial = None
        self._offsets_at: int | None = None
        self._offset_row = np.zeros(18)
        world.fast_hooks.append(self.tick)

    def tick(self, dt: float) -> None:
        w = self.world
        h = w.hand
        a = w.accel
        v = h.vibration
        k, s, r = self.alpha, self.filtered, self.radius_m
        s[0] += k * (a[0] / 1000.0 + v[0] - s[0])
        s[1] += k * (a[1] / 1000.0 + v[1] - s[1])
        s[2] += k * (a[2] / 1000.0 + v[2] - s[2])
        s[3] += k * (r * h.theta_accel[0] - s[3])
        s[4] += k * (r * h.theta_accel[1] - s[4])
        s[5] += k * (h.theta_rate[0] - s[5])
        s[6] += k * (h.theta_rate[1] - s[6])
        s[7] += k * (h.phi_rate[0] - s[7])
        s[8] += k * (h.phi_rate[1] - s[8])
        wob = h.wobble
        s[9] += k * (wob[0] - s[9])
        s[10] += k * (wob[1] - s[10])
        s[11] += k * (wob[2] - s[11])

    def _noise_row(self) -> np.ndarray:
        w = self.world
        if self._trial != w.trial_index or self._rng is None:
            self._trial = w.trial_index
            self._rng = np.random.default_rng([w.seed, w.trial_index, 4_000_001])
            self._noise = np.empty((0, 18))
        if len(self._noise) == 0:
            p = self.parts
            block = self._rng.standard_normal((NOISE_BLOCK, 3, 6))
            block[:, :, :3] *= p.accel_noise
            block[:, :, 3:] *= p.gyro_noise
            self._noise = block.reshape(NOISE_BLOCK, 18)
        row, self._noise = self._noise[0], self._noise[1:]
        return row

    def counts(self, t_s: float) -> np.ndarray:
        """IMU counts [3][6] (ax..gz) now."""
        h, s = self.world.hand, self.filtered
        gravity = units.GRAVITY_M_S2
        bz = s[2] + gravity
        th0, th1 = h.theta
        # per IMU: accel x y z, gyro x y z in the gripper's frame
        share = h.bending_share
        # fingers bend and close mostly about the vertical: gravity sees the bending's
        # tilted share and the closing axis's tilt; the tangential accel is horizontal
        gx0, gy0 = h.gravity_on_finger(0)
        gx1, gy1 = h.gravity_on_finger(1)
        physical = [
            s[0] + gravity * (share[0] * math.sin(th0) + h.droop[0] + gx0),
            s[1] + gravity * gy0 + s[3],
            bz, s[9], s[10] + share[0] * s[5], s[11] + s[7] + s[5],
            s[0] + gravity * (share[1] * math.sin(th1) + h.droop[1] + gx1),
            s[1] - gravity * gy1 - s[4],
            bz, s[9], s[10] + share[1] * s[6], s[11] - (s[8] + s[6]),
            s[0], s[1], bz, s[9], s[10], s[11],
        ]  # fmt: skip
        out = self.parts.matrix @ np.array(physical)
        out += self._offsets(t_s)
        out += self._noise_row()
        # the ufuncs in place: np.clip's wrapper alone cost as much as the product
        np.rint(out, out=out)
        np.minimum(out, 32767, out=out)
        np.maximum(out, -32768, out=out)
        return out.astype(np.int64).reshape(3, 6)

    def _offsets(self, t_s: float) -> np.ndarray:
        # the board's temperature moves over minutes: its offsets, once a second
        key = int(t_s)
        if key != self._offsets_at:
            self._offsets_at = key
            t = self.world.environment.board_temperature_c(float(key))
            self._offset_row = self.parts.offsets(t).reshape(18)
        return self._offset_row
