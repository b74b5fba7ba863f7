"""What the realistic world's sensor board digitises: IMUs, IR, tension and tactile.

Every signal follows a physical quantity through its device: the IMUs the fingers' and
body's mechanics (`imu`), the IR the fruit's position, orientation and reflectance
(`ir`), the tension FSR the axial force between the gripper's and the arm's halves of
the tension sensor, through its pins and silicone pad, the tactile FSR the left finger's
normal force where it sits under the silicone (`fsr`). Nothing here reads the grasp's
state or the speed of the slide.
"""

import math

import numpy as np

from rig.sim.twins.fsr import Fsr, Lag, PinDeadband
from rig.sim.twins.imu import ImuParts, ImuSampler
from rig.sim.twins.ir import IrSensor

ADC_BLOCK = 256


class RealisticBoardSignals:
    """Raw counts of the realistic world's board, one call per sample period."""

    def __init__(self, world, rate_hz: float) -> None:
        sim = world.config.sim
        self.world = world
        self.dt = 1.0 / rate_hz
        parts = np.random.default_rng([sim.rig_seed, 10])
        self.imu_parts = ImuParts(sim.imu, parts)
        self.imu = ImuSampler(world, self.imu_parts, sim.imu)
        self.ir = IrSensor(sim.ir, np.random.default_rng([sim.rig_seed, 11]), world)
        f = sim.fsr
        fr = np.random.default_rng([sim.rig_seed, 12])

        def u(r):
            return float(fr.uniform(r[0], r[1]))

        def part(ohm_newton):
            return Fsr(
                ohm_newton * (1 + fr.uniform(-1, 1) * f.part_to_part),
                u(f.activation_n),
                f.hysteresis,
                u(f.drift_per_decade),
            )

        self.tension_fsr = part(f.fsr402_ohm_newton)
        self.tactile_fsr = part(f.fsr400_ohm_newton)
        self.preload_n = u(f.tension_preload_n)
        self.pins = PinDeadband(u(f.pin_friction_n))
        self.pin_release_sq = f.pin_release_m_s2**2
        self.pad = Lag(u(f.silicone_lag_s))
        self.tactile_at_mm = u(f.tactile_position_mm)
        self.spread_mm = u(f.silicone_spread_mm)
        self.silicone = Lag(u(f.silicone_lag_s))
        self.front_mass_kg = f.front_mass_kg
        self.cable_n = u(f.cable_tug_n)
        self.cable_phase = u((0.0, 2 * math.pi))
        self.repeatability = f.repeatability
        self.adc_noise = f.adc_noise_counts
        self._trial = None
        self._rng: np.random.Generator | None = None
        self._last_sample_s = math.inf  # no sample yet: no gap to make up
        # the ADC noise of the next samples, as Python floats: the sums and roundings
        # below cost a third of this method on numpy scalars
        self._adc: list[list[float]] = []

    def _trial_noise(self) -> list[float]:
        w = self.world
        if self._trial != w.trial_index or self._rng is None:
            self._trial = w.trial_index
            self._rng = np.random.default_rng([w.seed, w.trial_index, 4_000_002])
            # single-part repeatability: each loading reads a little differently
            self.tension_fsr.gain = 1.0 + self._rng.normal(0, self.repeatability / 2)
            self.tactile_fsr.gain = 1.0 + self._rng.normal(0, self.repeatability / 2)
            self._adc = []
        if not self._adc:
            block = self._rng.standard_normal((ADC_BLOCK, 4))
            block[:, :3] *= self.adc_noise
            block[:, 3] *= self.ir.ripple
            self._adc = block.tolist()[::-1]  # popped from the end: first row first
        return self._adc.pop()

    def raw_counts(self, t_ns: int) -> tuple[np.ndarray, tuple[int, int, int]]:
        w = self.world
        t_s = t_ns / 1e9
        noise = self._trial_noise()
        imu = self.imu.counts(t_s)
        g = w.grasp
        pos = w._pos
        # nothing samples the board between trials, but its silicone and FSRs go on
        # relaxing: the first sample after such a gap advances them over all of it, or
        # a trial would open on the last one's final reading
        gap = t_s - self._last_sample_s
        self._last_sample_s = t_s
        dt = gap if gap > 1.5 * self.dt else self.dt

        # tension: what the fingers carry, the front mass's inertia, the cable's tug
        carried = g.friction_n if g is not None else 0.0
        inertia = -self.front_mass_kg * (w.accel[0] / 1000.0 + w.hand.vibration[0])
        cable = self.cable_n * math.sin(pos[0] / 60.0 + self.cable_phase)
        axial = carried + inertia + cable
        if w.hand.peak_knock > self.pin_release_sq:  # a knock since the last sample
            self.pins.jolt(axial)
        w.hand.peak_knock = 0.0
        through_pins = self.pins(axial)
        on_fsr = self.pad(self.preload_n + max(0.0, through_pins), dt)
        tension = self.tension_fsr.counts(on_fsr, dt)

        # tactile: the left finger's normal force, where the sensor sits, spread by the
        # silicone over the contact patch (Hertz: a = (3·N·R / 4E*)^(1/3))
        force = 0.0
        if g is not None and g.normal_n > 0.0:
            sp = g.specimen
            a = (3.0 * g.normal_n * sp.radius_mm / (4.0 * sp.contact_modulus_mpa)) ** (1 / 3)
            sigma = math.sqrt(a * a + self.spread_mm * self.spread_mm)
            # the sensor sits on the finger's centre line, the patch at the fruit's seat:
            # along the finger and up or down across its face
            off = g.contact_pos_mm - self.tactile_at_mm
            up = g.height_mm
            share = min(1.0, (2.54 / sigma) ** 2)  # the FSR 400's 5.08 mm active circle
            force = g.normal_n * share * math.exp(-0.5 * (off * off + up * up) / (sigma * sigma))
        tactile = self.tactile_fsr.counts(self.silicone(force, dt), dt)

        ir = self.ir.counts(g, pos, t_s, noise[3])
        ir_c, tension_c, tactile_c = (
            int(min(1023, max(0, round(v + n))))
            for v, n in zip((ir, tension, tactile), noise[:3], strict=True)
        )
        return imu, (ir_c, tension_c, tactile_c)
