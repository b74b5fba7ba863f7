"""The sensor board as the world drives it: three MPU6050s, IR, tension, tactile at 150 Hz.

Signals are produced as the real devices would digitise them (i16 IMU counts at ±4 g /
±500 °/s, 10-bit ADC counts through the paper's dividers) by `raw_counts`, and converted
to SI by `measure`. The pty board simulator sends the same raw counts over the real wire
format, so the real driver sees this physics too.

In the realistic world (the default) the counts come from the device models of
`board_signals`, and each sample reaches the host in the USB bridge's 4 ms bursts. The
ideal world's signals below are the first, clean ones, kept byte for byte for tests that
need exact figures: they read the grasp's own variables (whether the fruit is held, how
fast it slides), which is why they are not the default.
"""

import math

import numpy as np

from rig import units
from rig.board.features import BOARD_FEATURES, IMU_NAMES
from rig.samples import BoardReading
from rig.sim.physics.grasp import GraspState
from rig.sim.physics.world import SimWorld
from rig.sim.twins.stream import SimStream

__all__ = ["IMU_NAMES", "SimSensorBoard", "fsr_counts"]
ACCEL_NOISE_COUNTS = 27.0
GYRO_NOISE_COUNTS = 2.7
ADC_NOISE_COUNTS = 0.8
FINGER_BENDING_N_PER_RAD = 40.0
FINGER_CLOSE_RAD = 0.08
FINGER_SETTLE_S = 0.015  # the finger's own lag behind the force it carries
# vibration of the compliant fingers while the fruit slides (stick-slip)
RESONANCE_HZ = 28.0
RESONANCE_POLE = 0.86
SLIP_VIBRATION_M_S2_PER_MM_S = 0.012
SNAP_M_S2_PER_N = 1.6
SNAP_DPS_PER_N = 14.0
SNAP_HZ = 22.0
SNAP_DECAY_S = 0.045
IMU_COUPLING = np.array([1.0, 1.0, 0.35])  # the body IMU feels a third of it
# FSR conductance ∝ force above activation (Interlink datasheet, roughly)
FSR402_OHM_NEWTON = 6000.0
FSR400_OHM_NEWTON = 3000.0
FSR_ACTIVATION_N = 0.12
FSR_OPEN_OHM = 1e7
TENSION_PRELOAD_N = 0.05
# IR reflectance: phototransistor current into the 480 Ω divider resistor
IR_RESISTOR_OHM = 480.0
IR_MAX_CURRENT_A = 0.0075
IR_AMBIENT_CURRENT_A = 0.0002
IR_HALF_DISTANCE_MM = 6.0


def fsr_counts(force_n: float, ohm_newton: float) -> float:
    r = FSR_OPEN_OHM if force_n <= FSR_ACTIVATION_N else ohm_newton / force_n
    return units.divider_counts(r, 10_000.0)


class SimSensorBoard(SimStream):
    """Publishes `/board` samples computed from the world's state."""

    topic = "/board"
    message_type = BoardReading
    name = "simulated sensor board"
    features = BOARD_FEATURES

    def __init__(self, world: SimWorld, rate_hz: float = 150.0, clock_drift_ppm: float = 2000.0):
        super().__init__(world, rate_hz)
        self.clock_drift_ppm = clock_drift_ppm
        bias_rng = np.random.default_rng([world.seed, 1_000_001])
        self._accel_bias = bias_rng.normal(0, 0.03 * units.ACCEL_LSB_PER_G, (3, 3))
        self._gyro_bias = bias_rng.normal(0, 1.5 * units.GYRO_LSB_PER_DPS, (3, 3))
        self._boot_us = int(bias_rng.integers(0, 2**31))
        self._signals = None
        if world.realistic:
            from rig.sim.twins.board_signals import RealisticBoardSignals
            from rig.sim.twins.latency import UsbBursts

            self._signals = RealisticBoardSignals(world, rate_hz)
            self._stamps = UsbBursts(world.config.sim.streams, world.seed)
        w = 2 * math.pi * RESONANCE_HZ / rate_hz
        self._res_a1 = 2 * RESONANCE_POLE * math.cos(w)
        self._res_a2 = -(RESONANCE_POLE**2)
        self._res = np.zeros((2, 3, 6))
        self._seq = 0
        self._theta = 0.0
        self._phi = 0.0

    @property
    def bias_counts(self) -> np.ndarray:
        """This board's true IMU biases [3][6] in counts, which a calibration should find."""
        if self._signals is not None:
            t_s = self.world.t_ns / 1e9
            return self._signals.imu_parts.offsets(self.world.environment.board_temperature_c(t_s))
        return np.concatenate([self._accel_bias, self._gyro_bias], axis=1)

    def measure(self, t_ns: int) -> BoardReading:
        imu, (ir, tension, tactile) = self.raw_counts(t_ns)
        self._seq = (self._seq + 1) & 0xFFFF
        device_us = (self._boot_us + int(t_ns * (1 + self.clock_drift_ppm * 1e-6)) // 1000) % 2**32
        scale_a = units.GRAVITY_M_S2 / units.ACCEL_LSB_PER_G
        scale_g = math.radians(1.0 / units.GYRO_LSB_PER_DPS)
        return BoardReading(
            seq=self._seq,
            device_time_us=device_us,
            # the arrays' own round(): the same values as np.round, without its wrapper
            accel=(imu[:, :3] * scale_a).round(5).tolist(),
            gyro=(imu[:, 3:] * scale_g).round(6).tolist(),
            ir=ir,
            tension=tension,
            tactile=tactile,
        )

    def raw_counts(self, t_ns: int) -> tuple[np.ndarray, tuple[int, int, int]]:
        """What the board digitises at `t_ns`: IMU counts [3][6] (ax..gz) and IR, tension,
        tactile ADC counts. Call once per sample period, in order: the fingers' filters and
        the world's noise advance with each call."""
        if self._signals is not None:
            return self._signals.raw_counts(t_ns)
        w = self.world
        g = w.grasp  # the ideal world's (the realistic one has its own signals above)
        if not isinstance(g, GraspState):
            g = None
        rng = w.noise
        dt = 1.0 / self.rate_hz
        carried = g.friction_n if g is not None else 0.0
        slip_speed = abs(g.u_speed_mm_s) if g is not None else 0.0
        pressure = g.pressure if g is not None else (1.0 if w.valve_on else 0.0)

        # rigid motion and gravity (the tool frame is parallel to the base frame)
        a_arm = w.gripper_accel / 1000.0
        bent = carried / FINGER_BENDING_N_PER_RAD
        theta = self._theta + (bent - self._theta) * (1 - math.exp(-dt / FINGER_SETTLE_S))
        phi = pressure * FINGER_CLOSE_RAD
        theta_rate, phi_rate = (theta - self._theta) / dt, (phi - self._phi) / dt
        self._theta, self._phi = theta, phi
        accel = np.empty((3, 3))
        gyro = np.zeros((3, 3))
        accel[:] = a_arm + (0.0, 0.0, units.GRAVITY_M_S2)
        for i, sign in ((0, 1.0), (1, -1.0)):
            accel[i, 0] += units.GRAVITY_M_S2 * math.sin(theta)
            accel[i, 2] = a_arm[2] + units.GRAVITY_M_S2 * math.cos(theta)
            gyro[i, 1] = theta_rate
            gyro[i, 2] = sign * phi_rate

        # stick-slip vibration: a resonance of the fingers driven by the sliding speed
        drive = min(3.0, SLIP_VIBRATION_M_S2_PER_MM_S * slip_speed)
        excitation = rng.normal(0.0, 1.0, (3, 6)) * drive * IMU_COUPLING[:, None]
        ring = self._res_a1 * self._res[0] + self._res_a2 * self._res[1] + excitation
        self._res[1], self._res[0] = self._res[0], ring
        accel += ring[:, :3]
        gyro += ring[:, 3:] * 0.6  # rad/s per m/s², the fingers rock as they ring

        # snaps: a failure or release lets go of what the fingers carried
        if g is not None:
            for snap in g.snaps:
                age = (t_ns - snap.t_ns) / 1e9
                if 0.0 <= age < 8 * SNAP_DECAY_S:
                    ringing = math.exp(-age / SNAP_DECAY_S) * math.sin(2 * math.pi * SNAP_HZ * age)
                    accel[:, 0] += SNAP_M_S2_PER_N * snap.force_n * ringing * IMU_COUPLING
                    accel[:, 2] += 0.5 * SNAP_M_S2_PER_N * snap.force_n * ringing * IMU_COUPLING
                    gyro[:, 1] += (
                        math.radians(SNAP_DPS_PER_N * snap.force_n * ringing) * IMU_COUPLING
                    )

        accel_counts = np.clip(
            np.rint(
                accel / units.GRAVITY_M_S2 * units.ACCEL_LSB_PER_G
                + self._accel_bias
                + rng.normal(0, ACCEL_NOISE_COUNTS, (3, 3))
            ),
            -32768,
            32767,
        )
        gyro_counts = np.clip(
            np.rint(
                np.degrees(gyro) * units.GYRO_LSB_PER_DPS
                + self._gyro_bias
                + rng.normal(0, GYRO_NOISE_COUNTS, (3, 3))
            ),
            -32768,
            32767,
        )

        imu = np.concatenate([accel_counts, gyro_counts], axis=1).astype(np.int64)
        return imu, self._adc(rng)

    def _adc(self, rng) -> tuple[int, int, int]:
        g = self.world.grasp
        if g is not None and g.in_grasp:
            sp = g.specimen
            gap = max(0.5, 4.0 - (sp.diameter_mm - 27.0) / 4.0) + g.u_mm
            current = IR_AMBIENT_CURRENT_A + IR_MAX_CURRENT_A / (
                1 + (gap / IR_HALF_DISTANCE_MM) ** 2
            )
            under_sensor = max(0.0, 1.0 - g.u_mm / (0.7 * sp.radius_mm))
            tactile_force = g.normal_n * under_sensor
            tension_force = max(0.0, g.friction_n) + TENSION_PRELOAD_N
        else:
            current = IR_AMBIENT_CURRENT_A
            tactile_force = 0.0
            tension_force = TENSION_PRELOAD_N
        ir_v = min(units.ADC_REFERENCE_V, current * IR_RESISTOR_OHM)
        values = (
            ir_v / units.ADC_REFERENCE_V * units.ADC_FULL_SCALE,
            fsr_counts(tension_force, FSR402_OHM_NEWTON),
            fsr_counts(tactile_force, FSR400_OHM_NEWTON),
        )
        noise = rng.normal(0, ADC_NOISE_COUNTS, 3)
        ir_c, tension_c, tactile_c = (
            int(min(1023, max(0, round(v + n)))) for v, n in zip(values, noise, strict=True)
        )
        return ir_c, tension_c, tactile_c
