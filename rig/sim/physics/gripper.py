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


def closing_angle_rad(open_gap_mm: float, finger_length_mm: float, diameter_mm: float) -> float:
    """How far each finger closes before a fruit `diameter_mm` across stops it (rad)."""
    return max(0.0, (open_gap_mm - diameter_mm) / (2 * finger_length_mm))


class Gripper:
    """Pressure, two fingers and the body's vibration, advanced at 1 kHz."""

    def __init__(self, cfg: SimWorldConfig, parts: np.random.Generator, session) -> None:
        f, a = cfg.fingers, cfg.arm

        def u(r):
            return float(parts.uniform(r[0], r[1]))

        self.tau_p = f.pressure_time_constant_s
        self.supply = 1.0 + float(session.uniform(-1, 1)) * cfg.grasp.supply_variation
        self.pressure = 0.0
        self.setting = 1.0  # a pressure regulator's setting (the world passes it on)
        self.valve_on = False
        self.bend = [u(f.bending_n_per_rad) for _ in range(2)]
        self.wn = [2 * math.pi * u(f.natural_hz) for _ in range(2)]
        self.zeta = [u(f.damping_ratio) for _ in range(2)]
        self.tug_n = [u(f.cable_tug_n) for _ in range(2)]
        self.tug_phase = [u((0, 2 * math.pi)) for _ in range(2)]
        # the closing axis leans off the vertical by a few degrees, in its own direction
        tilt = [math.radians(u(f.closing_axis_tilt_deg)) for _ in range(2)]
        azimuth = [u((0.0, 2 * math.pi)) for _ in range(2)]
        self.tilt_x = [math.sin(t) * math.cos(a) for t, a in zip(tilt, azimuth, strict=True)]
        self.tilt_y = [math.sin(t) * math.sin(a) for t, a in zip(tilt, azimuth, strict=True)]
        self.bending_share = [u(f.bending_gravity_share) for _ in range(2)]
        self.vertical_bend = [u(f.vertical_bending_n_per_rad) for _ in range(2)]
        self.droop = [0.0, 0.0]  # vertical bending under the fruit's weight (rad)
        self.wobble_lever_m = u(a.wobble_lever_mm) / 1000.0
        self.transmission_rad = math.radians(u(a.transmission_error_arcmin) / 60.0)
        self.wobble_dirs = [parts.normal(0, 1, 3) for _ in range(a.harmonics)]
        self.wobble_dirs = [(d / np.linalg.norm(d)).tolist() for d in self.wobble_dirs]
        self.wobble = [0.0, 0.0, 0.0]  # the tool's angular rate as it shakes, rad/s
        self._vib_vel = [0.0, 0.0, 0.0]
        self.shock = (u(f.valve_shock_m_s2), 2 * math.pi * u(f.valve_shock_hz))
        self.shock_decay = f.valve_shock_decay_s
        self.open_gap, self.length = f.open_gap_mm, f.finger_length_mm
        self.empty_close = f.empty_close_rad
        self.free_bend = f.free_bend_rad
        self.close_rate = f.empty_close_rate_rad_s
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
        self._odd = False
        self._settled = False
        # the largest squared body acceleration (x, z) since a part last looked (m²/s⁴)
        self.peak_knock = 0.0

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
        vertical_n: float = 0.0,
    ) -> bool:
        """Advance by `dt` with the arm at `speed_mm_s`, the fingers carrying `carried_n`
        along the axis, and a fruit of diameter `fruit_between` (mm) between them.

        Returns whether the slower mechanics (bending, vibration) advanced this call."""
        self.t_s += dt
        target = self.supply * self.setting if self.valve_on else 0.0
        p = self.pressure + (target - self.pressure) * min(1.0, dt / self.tau_p)
        self.pressure = p

        # closing: to the fruit, or to each other; fast once the fruit has gone
        phi, phi_rate = self.phi, self.phi_rate
        if fruit_between is not None:
            # the free bend grows with the pressure until the fruit stops it
            blocked = closing_angle_rad(self.open_gap, self.length, fruit_between)
            goal = min(min(p, 1.0) * self.free_bend, blocked)
            k = min(1.0, dt / self.tau_p)
            for i in (0, 1):
                rate = (goal - phi[i]) * k / dt
                phi_rate[i] = rate
                phi[i] += rate * dt
        else:
            # nothing between them: they swing shut at the flow-limited rate as far as
            # the pressure bends them, and knock where they meet
            goal = min(min(p, 1.0) * self.free_bend, self.empty_close)
            meet = goal == self.empty_close
            for i in (0, 1):
                step = max(-self.close_rate * dt, min(self.close_rate * dt, goal - phi[i]))
                was = phi_rate[i]
                phi_rate[i] = step / dt
                phi[i] += step
                arrived = abs(goal - phi[i]) < 1e-9
                if i == 0 and arrived and meet and was > 0.5 * self.close_rate:
                    self.shocks.append((self.t_s, 0.8 * was))  # the fingertips meet
        # the rest is mechanics below 50 Hz that only the sensors feel: it is integrated
        # at 500 Hz (every other step, over both), which resolves it and halves its cost
        self._odd = not self._odd
        if self._odd:
            return False
        dt = 2 * dt

        # bending under the axial load and the cable's tug (which follows the arm's x)
        theta, theta_rate = self.theta, self.theta_rate
        half = 0.5 * carried_n
        for i in (0, 1):
            tug = self.tug_n[i] * math.sin(x_mm / 40.0 + self.tug_phase[i])
            if not self._settled:  # the world starts with the fingers at rest on the tug
                theta[i] = tug / self.bend[i]
            w = self.wn[i]
            acc = (
                w * w * ((half + tug) / self.bend[i] - theta[i])
                - 2 * self.zeta[i] * w * theta_rate[i]
            )
            theta_rate[i] += acc * dt
            theta[i] += theta_rate[i] * dt
            self.theta_accel[i] = acc
        self._settled = True

        # the fruit's weight and the string's vertical pull, shared by the two fingers,
        # bend them down a little; the fingers settle on it over their own period
        for i in (0, 1):
            goal = 0.5 * vertical_n / self.vertical_bend[i]
            self.droop[i] += (goal - self.droop[i]) * min(1.0, dt * self.wn[i] / 3)

        # the arm: speed harmonics and the structural mode rung by acceleration changes
        scale = speed_mm_s / 20.0
        vx = vy = vz = 0.0
        if scale > 0.01:
            step = 2 * math.pi * self.vib_f1 * scale * dt
            amp0 = self.vib_amp * scale
            phase, weights, sin = self.vib_phase, self.vib_weights, math.sin
            for h, d in enumerate(self.vib_dirs):
                ph = phase[h] + step * (h + 1)
                phase[h] = ph
                amp = amp0 * weights[h] * sin(ph)
                vx += amp * d[0]
                vy += amp * d[1]
                vz += amp * d[2]
        w, z = self.mode_w, self.mode_zeta
        ww, zw2 = w * w, 2 * z * w
        mode, mode_rate = self.mode, self.mode_rate
        out = [vx, vy, vz]
        for i in (0, 1, 2):
            # the structure follows a third of the commanded acceleration, with lag
            goal_a = 0.0003 * accel_mm_s2[i]
            acc = ww * (goal_a - mode[i]) - zw2 * mode_rate[i]
            rate = mode_rate[i] + acc * dt
            mode_rate[i] = rate
            mode[i] += rate * dt
            out[i] += mode[i] - goal_a
        if self.shocks:  # shocks ring the body along its axes
            alive = []
            for start, amp in self.shocks:
                age = self.t_s - start
                if age < 6 * self.shock_decay:
                    alive.append((start, amp))
                    ring = amp * math.exp(-age / self.shock_decay) * math.sin(self.shock[1] * age)
                    out[0] += 0.6 * ring
                    out[2] += ring
            self.shocks = alive
        self.vibration = out
        self.peak_knock = max(self.peak_knock, out[0] * out[0] + out[2] * out[2])
        # the shaking tool turns a little about the wrist: its vibration speed / lever
        vv, wob = self._vib_vel, self.wobble
        for i in (0, 1, 2):
            vv[i] = 0.99 * vv[i] + out[i] * dt  # leaky: the rigid motion is not shaking
        wob[0], wob[1], wob[2] = (
            vv[1] / self.wobble_lever_m,
            -vv[0] / self.wobble_lever_m,
            0.3 * vv[0] / self.wobble_lever_m,
        )
        if scale > 0.01:
            # the drives' transmission error: the tool turns by it at each harmonic
            base = 2 * math.pi * self.vib_f1 * scale * self.transmission_rad
            for h, d in enumerate(self.wobble_dirs):
                rate = base * (h + 1) * self.vib_weights[h] * math.cos(self.vib_phase[h] + h)
                wob[0] += rate * d[0]
                wob[1] += rate * d[1]
                wob[2] += rate * d[2]
        return True

    def gravity_on_finger(self, i: int) -> tuple[float, float]:
        """How much of the closing angle gravity sees on the IMU's x and y (the closing
        axis is tilted)."""
        return self.tilt_x[i] * self.phi[i], self.tilt_y[i] * self.phi[i]
