"""The realistic fruit in the grasp: pads that shear, an interface that creeps and slides,
a fruit that turns and settles, and a fruit that falls away once it leaves the fingers.

Along the finger axis (+X of the base, towards the stand) the fruit sits on two silicone
pads. The pads shear elastically (stiffness `pad_shear`), so the fruit moves a little as
the load rises without the skin sliding. The skin-silicone interface creeps below its
static limit, at a speed that falls a decade per `creep_ratio_per_decade` of the force
ratio, and slides under kinetic friction above it, with a ripple from the knobby
texture. Slip is the interface sliding (`u_mm`, `u_speed_mm_s`: what `/sim/truth`
reports); the sensors never see those, only the fruit's position, its contact forces and
its orientation.

The string (or the pedicel on a plant) pulls at the calyx, on the fruit's surface, so a
string that is not in line with the calyx turns the fruit about the contact axis once
its torque beats the torsional friction of the two patches; that moves the calyx, and
with it the string's length and tension. A fruit whose centre passes the fingertips
leaves the fingers, and then flies free on its string under gravity.
"""

import math

from rig.config_sim import SimWorldConfig
from rig.sim.physics.gripper import closing_angle_rad
from rig.sim.physics.plant import Truss
from rig.sim.physics.tomato import Tomato

SLIP_SPEED_THRESHOLD_MM_S = 0.5
GRAVITY_MM_S2 = 9806.65
AIR_DAMPING_PER_S = 1.5  # a falling cherry tomato: drag is small over tens of ms


class FruitInGrasp:
    """Everything about the fruit that changes within a trial; advanced at 1 kHz."""

    def __init__(self, tomato: Tomato, cfg: SimWorldConfig, gripper_mm, mount: str) -> None:
        g = cfg.grasp
        self.specimen = tomato
        self.mount = mount
        self.on_magnet = mount == "magnet"
        self.r = tomato.radius_mm
        self.m_kg = tomato.mass_g / 1000.0
        self.exit_mm = g.exit_fraction_of_radius * self.r
        self.pad_damping = g.pad_damping_n_s_per_mm
        self.sliding_damping = g.sliding_damping_n_s_per_mm
        self.creep_decade = g.creep_ratio_per_decade
        self.torsion_damping = g.torsion_damping_n_mm_s
        self.inertia_kg_mm2 = 0.4 * self.m_kg * self.r * self.r
        self.string_damping = cfg.string.damping_n_s_per_mm
        # the pressure (fraction of the working one) that bends the fingers onto this
        # fruit: below it they do not touch it; above it the rest presses them on it
        f = cfg.fingers
        blocked = closing_angle_rad(f.open_gap_mm, f.finger_length_mm, tomato.diameter_mm)
        self.touch_pressure = min(blocked / f.free_bend_rad, 0.95)
        # the fruit's place along the fingers, from the nominal seat (+ towards the tips)
        self.seat_mm = tomato.seat_offset_mm
        self.height_mm = tomato.seat_height_mm  # above the fingers' centre line
        self.x = 0.0  # fruit centre from its seat (mm): pad shear + interface slide + settle
        self.v = 0.0
        self.u_mm = 0.0  # interface slide: the truth's displacement
        self.u_speed_mm_s = 0.0
        self.sliding = False
        self.settle_mm = 0.0
        self.t_pressed_s = 0.0
        # calyx angle in the X-Z plane from +X (towards the string), and its rate
        self.psi = 0.0
        self.omega = 0.0
        self.turning = False
        self.in_grasp = True
        self.anchored = True
        self.released_at_ns: int | None = None
        self.tension_n = 0.0
        self.friction_n = 0.0  # the axial force the fingers carry (what the arm feels)
        self.normal_n = 0.0  # per contact
        self.lift_n = 0.0  # the string's upward pull on the fruit
        self.free_pos: list[float] | None = None  # world position once out of the fingers
        self.free_vel = [0.0, 0.0, 0.0]
        gx, gy, gz = (float(c) for c in gripper_mm)
        # the string's anchor (or the truss) ahead and a little above, as on the stand
        string_length = 60.0
        # (the stand holds the fruit: the anchor is where it is, whatever its height in
        # the fingers)
        anchor = (gx + string_length, gy, gz + self.height_mm + 8.0)
        self.psi = math.atan2(8.0, string_length - self.r) + math.radians(
            tomato.calyx_misalignment_deg
        )
        cx, cy, cz = self._calyx((gx + self.seat_mm, gy, gz + self.height_mm))
        rest = math.dist(anchor, (cx, cy, cz))
        self.truss: Truss | None = None
        if mount == "plant":
            # the pedicel leaves the calyx towards where the stand's string would be
            d = [a - c for a, c in zip(anchor, (cx, cy, cz), strict=True)]
            norm = math.sqrt(sum(v * v for v in d))
            length = tomato.pedicel_length_mm
            root = tuple(c + length * v / norm for c, v in zip((cx, cy, cz), d, strict=True))
            self.truss = Truss(tomato, cfg.plant, root, (cx, cy, cz))
            self.rest_mm = length + 0.5  # hanging, just slack
        else:
            self.anchor = anchor
            self.rest_mm = rest + tomato.string_slack_mm
            self.k_string = tomato.string_stiffness_n_per_mm
        self._ext: float | None = None

    # --- what the sensors may see: positions, orientation, forces ------------------

    @property
    def contact_pos_mm(self) -> float:
        """Where the fruit's centre sits along the fingers, from the nominal seat."""
        return self.seat_mm + self.x

    def world_position(self, gripper_mm) -> tuple[float, float, float]:
        if self.free_pos is not None:
            x, y, z = self.free_pos
            return (x, y, z)
        return (
            gripper_mm[0] + self.contact_pos_mm,
            gripper_mm[1],
            gripper_mm[2] + self.height_mm,
        )

    def _calyx(self, centre) -> tuple[float, float, float]:
        return (
            centre[0] + self.r * math.cos(self.psi),
            centre[1],
            centre[2] + self.r * math.sin(self.psi),
        )

    # --- the truth's view ------------------------------------------------------------

    @property
    def state(self) -> str:
        if not self.in_grasp:
            return "failed_grasp"
        if not self.anchored:
            return "successful_pick"
        if abs(self.u_speed_mm_s) > SLIP_SPEED_THRESHOLD_MM_S:
            return "slip"
        return "no_slip"

    # --- dynamics --------------------------------------------------------------------

    def release_anchor(self, t_ns: int) -> None:
        """The magnet lets go of the string (or the pedicel broke)."""
        if self.anchored:
            self.anchored = False
            self.released_at_ns = t_ns

    def _pull(self, centre, dt: float, t_ns: int) -> tuple[float, float, float]:
        """The string's (or pedicel's) force on the fruit at its calyx, N (x, y, z)."""
        if not self.anchored:
            self.tension_n = 0.0
            if self.truss is not None:  # the truss swings on after the pedicel broke
                self.truss.step((0.0, 0.0, 0.0), dt)
            return 0.0, 0.0, 0.0
        cx, cy, cz = self._calyx(centre)
        if self.truss is not None:
            ax, ay, az = self.truss.position
        else:
            ax, ay, az = self.anchor
        rx, ry, rz = ax - cx, ay - cy, az - cz
        dist = math.sqrt(rx * rx + ry * ry + rz * rz)
        ext = dist - self.rest_mm
        rate = 0.0 if self._ext is None else (ext - self._ext) / dt
        self._ext = ext
        if self.truss is not None:
            tension = self.truss.pedicel_tension(ext, rate)
        elif ext > 0:
            tension = max(0.0, self.k_string * ext + self.string_damping * rate)
        else:
            tension = 0.0
        self.tension_n = tension
        if tension <= 0.0 or dist <= 0.0:
            if self.truss is not None:
                self.truss.step((0.0, 0.0, 0.0), dt)
            return 0.0, 0.0, 0.0
        f = (tension * rx / dist, tension * ry / dist, tension * rz / dist)
        if self.truss is not None:
            self.truss.step(f, dt)
            if self.truss.breaks(tension, (rx / dist, ry / dist, rz / dist)):
                self.release_anchor(t_ns)
        return f

    def step(
        self, gripper_mm, gripper_vel, gripper_accel, pressure: float, dt: float, t_ns: int
    ) -> None:
        """Advance by `dt` seconds with the gripper at `gripper_mm` (mm, mm/s, mm/s²)."""
        if self.free_pos is not None:
            self._fly(self.free_pos, dt, t_ns)
            return
        sp = self.specimen
        centre = self.world_position(gripper_mm)
        fx, _, fz = self._pull(centre, dt, t_ns)
        self.lift_n = fz

        # normal force: the valve's pressure, less as the fruit slides out past the tips
        pos = self.contact_pos_mm
        if pos < self.exit_mm:
            out = max(0.0, pos) / self.exit_mm
            # the converging fingers grip harder towards the tips, until the fruit's
            # centre nears them and the contact falls away
            contact = (1.0 + sp.wedge_gain * out) * (1.0 - out**6)
        else:
            contact = 0.0
        # `grip_force_n` at the working pressure; what bends the fingers to the fruit
        # does not press on it
        touch = self.touch_pressure
        pressing = max(0.0, (pressure - touch) / (1.0 - touch))
        n = pressing * sp.grip_force_n * max(0.0, contact)
        self.normal_n = n
        if pressing > 0.5:
            self.t_pressed_s += dt
            # the pads conform and draw the fruit towards the palm once pressed on it (the
            # grip then holds far more than the draw asks); no skin slides
            self.settle_mm = -sp.settle_mm * (1.0 - math.exp(-self.t_pressed_s / sp.settle_time_s))
        if pressing == 0.0 and self.u_mm == 0.0:
            self.friction_n = 0.0
            if gripper_vel[0] or gripper_vel[1] or gripper_vel[2]:
                # the fingers never closed on it: the arm moves off without the fruit
                self._leave(gripper_mm, (0.0, 0.0, 0.0), t_ns)
            return  # not yet gripped: the stand's mount (or the plant) holds it

        # the fruit on its sheared pads
        k = sp.pad_shear_n_per_mm * max(min(contact, 1.0), 0.05)
        shear = self.x - self.u_mm - self.settle_mm
        carried = k * shear + self.pad_damping * (self.v - self.u_speed_mm_s)
        drive = fx - self.m_kg * gripper_accel[0] / 1000.0
        self.v += (drive - carried) / self.m_kg * 1000.0 * dt
        self.x += self.v * dt
        if self.seat_mm + self.x < -3.0:  # against the palm
            self.x, self.v = -3.0 - self.seat_mm, 0.0

        # the interface: creep below the static limit, kinetic sliding above it
        demand = k * (self.x - self.u_mm - self.settle_mm)
        patch = 1.0 + sp.friction_patchiness * math.sin(
            2 * math.pi * self.u_mm / sp.patch_length_mm + sp.patch_phase
        )
        static = 2.0 * sp.static_friction * patch * n
        if not self.sliding:
            ratio = abs(demand) / static if static > 0 else 10.0
            if ratio <= 1.0:
                speed = 0.0
                if ratio > 0.5:
                    speed = sp.creep_speed_at_limit_mm_s * 10.0 ** (
                        (ratio - 1.0) / self.creep_decade
                    )
                self.u_speed_mm_s = math.copysign(speed, demand)
                self.u_mm += self.u_speed_mm_s * dt
            else:
                self.sliding = True
        if self.sliding:
            ripple = 1.0 + sp.knob_ripple * math.sin(2 * math.pi * self.u_mm / sp.knob_spacing_mm)
            kinetic = 2.0 * sp.kinetic_friction * patch * n * ripple
            direction = math.copysign(1.0, self.u_speed_mm_s if self.u_speed_mm_s else demand)
            target = self.x - self.settle_mm - direction * kinetic / k
            speed = (target - self.u_mm) / (dt + self.sliding_damping / k)
            if speed * direction <= 0.0:
                self.sliding = False
                self.u_speed_mm_s = 0.0
            else:
                self.u_speed_mm_s = speed
                self.u_mm += speed * dt
        self.friction_n = k * (self.x - self.u_mm - self.settle_mm)

        self._turn(fx, fz, n, dt)
        if self.contact_pos_mm >= self.exit_mm:
            self._leave(gripper_mm, gripper_vel, t_ns)

    def _turn(self, fx: float, fz: float, n: float, dt: float) -> None:
        """The string's torque about the contact axis against the patches' torsion."""
        sp = self.specimen
        t = math.hypot(fx, fz)
        torque = self.r * t * math.sin(math.atan2(fz, fx) - self.psi) if t > 0 else 0.0
        # Hertz: patch radius a = (3·N·R / 4E*)^(1/3), E* in N/mm²
        a = (3.0 * max(n, 1e-6) * self.r / (4.0 * sp.contact_modulus_mpa)) ** (1.0 / 3.0)
        hold = 2.0 * (2.0 / 3.0) * sp.static_friction * n * a
        if not self.turning:
            if abs(torque) <= hold:
                return
            self.turning = True
        slide = 2.0 * (2.0 / 3.0) * sp.kinetic_friction * n * a
        direction = math.copysign(1.0, self.omega if self.omega else torque)
        accel = (torque - direction * slide - self.torsion_damping * self.omega) / (
            self.inertia_kg_mm2 / 1000.0
        )
        omega = self.omega + accel * dt
        if omega * direction <= 0.0:
            self.turning, self.omega = False, 0.0
            return
        self.omega = omega
        self.psi += omega * dt

    def _leave(self, gripper_mm, gripper_vel, t_ns: int) -> None:
        self.in_grasp = False
        self.normal_n = self.friction_n = 0.0
        self.u_speed_mm_s = 0.0
        self.free_pos = list(self.world_position(gripper_mm))
        self.free_vel = [gripper_vel[0] + self.v, gripper_vel[1], gripper_vel[2]]

    def _fly(self, p: list[float], dt: float, t_ns: int) -> None:
        """Out of the fingers (at `p`, moved in place): gravity, the string, a little drag."""
        v, m = self.free_vel, self.m_kg
        fx, fy, fz = self._pull(p, dt, t_ns)
        # written out per axis: this runs every step for the rest of a failed trial
        v[0] += (fx / m * 1000.0 - AIR_DAMPING_PER_S * v[0]) * dt
        v[1] += (fy / m * 1000.0 - AIR_DAMPING_PER_S * v[1]) * dt
        v[2] += (fz / m * 1000.0 - AIR_DAMPING_PER_S * v[2] - GRAVITY_MM_S2) * dt
        p[0] += v[0] * dt
        p[1] += v[1] * dt
        p[2] += v[2] * dt
