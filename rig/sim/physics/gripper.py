"""The realistic gripper and arm: valve pressure, compliant fingers, vibration, cable tug.

Each finger is a damped rotational oscillator about its hinge: the axial load it carries
(half of what the fruit pulls, plus the tug of its cable) bends it by load/stiffness at
rest, and it rings at its own frequency when the load changes fast (stick-slip, a failure,
a release). The fingers close under pressure until they meet the fruit, or each other
when there is none between them. The valve's solenoid knocks the body when it switches.
The arm's joints shake the gripper while it moves, with harmonics that scale with the
speed, and the structure rings at each change of acceleration. Every quantity here is
mechanical (angles, rates, accelerations); the IMUs in `rig.sim.twins.imu` sample it.
"""

import math

import numpy as np

from rig.config_sim import SimWorldConfig


class Gripper:
    """Pressure, two fingers and the body's vibration, advanced at 1 kHz."""

    def __init__(self, cfg: SimWorldConfig, parts: np.random.Generator, session) -> None:
        f, a = cfg.fingers, cfg.arm

        def u(r):
            return float(parts.uniform(r[0], r[1]))

        self.tau_p = f.pressure_time_constant_s
        self.supply = 1.0 + float(session.uniform(-1, 1)) * cfg.grasp.supply_variation
        self.pressure = 0.0
        self.valve_on = False
        self.bend = [u(f.bending_n_per_rad) for _ in range(2)]
        self.wn = [2 * math.pi * u(f.natural_hz) for _ in range(2)]
        self.zeta = [u(f.damping_ratio) for _ in range(2)]
        self.tug_n = [u(f.cable_tug_n) for _ in range(2)]
        self.tug_phase = [u((0, 2 * math.pi)) for _ in range(2)]
        self.tilt = [math.radians(u(f.closing_axis_tilt_deg)) for _ in range(2)]
        self.shock = (u(f.valve_shock_m_s2), 2 * math.pi * u(f.valve_shock_hz))
        self.shock_decay = f.valve_shock_decay_s
        self.open_gap, self.length = f.open_gap_mm, f.finger_length_mm
        self.empty_close = f.empty_close_rad
        self.theta = [0.0, 0.0]  # bending about the hinge (rad)
        self.theta_rate = [0.0, 0.0]
        self.theta_accel = [0.0, 0.0]
        self.phi = [0.0, 0.0]  # closing (rad)
        self.phi_rate = [0.0, 0.0]
        self.shocks: list[tuple[float, float]] = []  # (start s, amplitude m/s²)
        # the arm: harmonic amplitudes, directions and phases; the structural mode
        self.vib_amp = u(a.vibration_m_s2_at_20_mm_s)
        self.vib_f1 = u(a.fundamental_hz_at_20_mm_s)
        self.vib_dirs = [parts.normal(0, 1, 3) for _ in range(a.harmonics)]
        self.vib_dirs = [(d / np.linalg.norm(d)).tolist() for d in self.vib_dirs]
        self.vib_weights = [1.0 / (h + 1) for h in range(a.harmonics)]
        self.vib_phase = [0.0] * a.harmonics
        self.mode_w = 2 * math.pi * u(a.mode_hz)
        self.mode_zeta = a.mode_damping_ratio
        self.mode = [0.0, 0.0, 0.0]  # the structure's share of the acceleration, m/s²
        self.mode_rate = [0.0, 0.0, 0.0]
        self.vibration = [0.0, 0.0, 0.0]  # m/s², added to the gripper's rigid motion
        self.t_s = 0.0

    def set_valve(self, on: bool) -> None:
        if on != self.valve_on:
            self.shocks.append((self.t_s, self.shock[0] * (1.0 if on else 0.6)))
        self.valve_on = on

    def step(
        self,
        dt: float,
        speed_mm_s: float,
        accel_mm_s2,
        carried_n: float,
        fruit_between: float | None,
        x_mm: float,
    ) -> None:
        """Advance by `dt` with the arm at `speed_mm_s`, the fingers carrying `carried_n`
        along the axis, and a fruit of diameter `fruit_between` (mm) between them."""
        self.t_s += dt
        target = self.supply if self.valve_on else 0.0
        self.pressure += (target - self.pressure) * min(1.0, dt / self.tau_p)

        # closing: to the fruit, or to each other; fast once the fruit has gone
        if fruit_between is not None:
            blocked = max(0.0, (self.open_gap - fruit_between) / (2 * self.length))
            tau = self.tau_p
        else:
            blocked, tau = self.empty_close, 0.012
        for i in range(2):
            goal = min(self.pressure, 1.0) * blocked
            rate = (goal - self.phi[i]) * min(1.0, dt / tau) / dt
            self.phi_rate[i] = rate
            self.phi[i] += rate * dt
            if fruit_between is None and self.phi[i] >= self.empty_close - 1e-3 and rate > 5.0:
                self.shocks.append((self.t_s, 0.4 * rate))  # the fingertips meet

        # bending under the axial load and the cable's tug (which follows the arm's x)
        for i in range(2):
            tug = self.tug_n[i] * math.sin(x_mm / 40.0 + self.tug_phase[i])
            rest = (0.5 * carried_n + tug) / self.bend[i]
            w, z = self.wn[i], self.zeta[i]
            acc = w * w * (rest - self.theta[i]) - 2 * z * w * self.theta_rate[i]
            self.theta_rate[i] += acc * dt
            self.theta[i] += self.theta_rate[i] * dt
            self.theta_accel[i] = acc

        # the arm: speed harmonics and the structural mode rung by acceleration changes
        scale = speed_mm_s / 20.0
        vib = [0.0, 0.0, 0.0]
        if scale > 0.01:
            for h, d in enumerate(self.vib_dirs):
                self.vib_phase[h] += 2 * math.pi * self.vib_f1 * (h + 1) * scale * dt
                amp = self.vib_amp * scale * self.vib_weights[h] * math.sin(self.vib_phase[h])
                vib[0] += amp * d[0]
                vib[1] += amp * d[1]
                vib[2] += amp * d[2]
        w, z = self.mode_w, self.mode_zeta
        for i in range(3):
            # the structure follows a third of the commanded acceleration, with lag
            goal = 0.3 * accel_mm_s2[i] / 1000.0
            acc = w * w * (goal - self.mode[i]) - 2 * z * w * self.mode_rate[i]
            self.mode_rate[i] += acc * dt
            self.mode[i] += self.mode_rate[i] * dt
            vib[i] += self.mode[i] - goal
        # shocks ring the body along its axes
        alive = []
        for start, amp in self.shocks:
            age = self.t_s - start
            if age < 6 * self.shock_decay:
                alive.append((start, amp))
                ring = amp * math.exp(-age / self.shock_decay) * math.sin(self.shock[1] * age)
                vib[0] += 0.6 * ring
                vib[2] += ring
        self.shocks = alive
        self.vibration = vib

    def gravity_on_finger(self, i: int) -> float:
        """How much of the closing angle gravity sees (the closing axis is tilted)."""
        return math.sin(self.tilt[i]) * self.phi[i]
