"""The fruit between the fingers: string, compliant link and friction, one 1 kHz step.

Coordinates are along the finger axis (+X of the base, pointing at the stand). `u` is
how far the fruit has slid from its seat towards the fingertips (mm). The string pulls
the fruit towards its anchor; the fingers hold it by friction bounded by μ·N on each of
the two contacts; N follows the valve's pressure and falls as the fruit slides out of
the contact. Slip, failure and pick are what these forces do, never scheduled.
"""

import math
from dataclasses import dataclass, field

from rig.sim.physics.specimen import Specimen

PRESSURE_TIME_CONSTANT_S = 0.12
STRING_DAMPING_N_S_PER_MM = 0.0015
# The knobby silicone resists sliding more the faster it slides (viscous part of its
# friction), so a slip creeps rather than jumps.
SILICONE_DAMPING_N_S_PER_MM = 0.04
SLIP_SPEED_THRESHOLD_MM_S = 0.5
# The contact ends when the fruit's centre passes the fingertips; the fingers are
# about as long as a tomato is wide.
EXIT_FRACTION_OF_RADIUS = 1.0


@dataclass
class Snap:
    """A sudden release of the force the fingers carried: it rings in the IMUs."""

    t_ns: int
    force_n: float


@dataclass
class GraspState:
    """Everything that changes within a trial."""

    specimen: Specimen
    anchor: tuple[float, float, float]
    rest_length_mm: float
    on_magnet: bool
    u_mm: float = 0.0
    u_speed_mm_s: float = 0.0
    pressure: float = 0.0  # fraction of full valve pressure
    in_grasp: bool = True
    anchored: bool = True
    released_at_ns: int | None = None
    tension_n: float = 0.0
    friction_n: float = 0.0  # force the fingers carry along the axis (= what the arm feels)
    normal_n: float = 0.0
    extension_mm: float = 0.0
    sliding: bool = False
    snaps: list[Snap] = field(default_factory=list)

    @property
    def exit_mm(self) -> float:
        return EXIT_FRACTION_OF_RADIUS * self.specimen.radius_mm

    @property
    def state(self) -> str:
        if not self.in_grasp:
            return "failed_grasp"
        if not self.anchored:
            return "successful_pick"
        if abs(self.u_speed_mm_s) > SLIP_SPEED_THRESHOLD_MM_S:
            return "slip"
        return "no_slip"


def seat(specimen: Specimen, gripper_mm, on_magnet: bool) -> GraspState:
    """Seat the fruit between the open fingers, string just slack towards the stand.

    The anchor sits ahead (+X) and a little above the fruit, as on the paper's stand.
    """
    string_length = 60.0
    anchor = (gripper_mm[0] + string_length, gripper_mm[1], gripper_mm[2] + 8.0)
    dist = math.dist(anchor, gripper_mm)
    return GraspState(specimen, anchor, dist + specimen.string_slack_mm, on_magnet)


def step(
    g: GraspState,
    gripper_mm,
    gripper_accel_x_mm_s2: float,
    valve_on: bool,
    dt: float,
    t_ns: int,
    setting: float = 1.0,
) -> None:
    """Advance the grasp by `dt` seconds with the gripper at `gripper_mm`; `setting` is a
    pressure regulator's, a fraction of the working pressure."""
    sp = g.specimen
    target = setting if valve_on else 0.0
    g.pressure += (target - g.pressure) * min(1.0, dt / PRESSURE_TIME_CONSTANT_S)
    if not g.in_grasp:
        g.tension_n = g.friction_n = g.normal_n = 0.0
        g.u_speed_mm_s = 0.0
        return

    # string: spring-damper between the fruit and its anchor, slack when short
    fx = gripper_mm[0] + g.u_mm
    rx, ry, rz = g.anchor[0] - fx, g.anchor[1] - gripper_mm[1], g.anchor[2] - gripper_mm[2]
    dist = math.sqrt(rx * rx + ry * ry + rz * rz)
    extension = dist - g.rest_length_mm
    ext_rate = (extension - g.extension_mm) / dt
    g.extension_mm = extension
    if g.anchored and extension > 0:
        tension = max(
            0.0, sp.string_stiffness_n_per_mm * extension + STRING_DAMPING_N_S_PER_MM * ext_rate
        )
    else:
        tension = 0.0
    g.tension_n = tension
    axial = tension * rx / dist if dist > 0 else 0.0

    # friction capacity: two contacts, falling as the fruit slides out past the tips
    contact = max(0.0, 1.0 - (g.u_mm / g.exit_mm) ** 4)
    g.normal_n = g.pressure * sp.grip_force_n * contact
    static = 2 * sp.static_friction * g.normal_n
    kinetic = 2 * sp.kinetic_friction * g.normal_n
    m = sp.mass_g / 1000.0
    inertial = -m * gripper_accel_x_mm_s2 / 1000.0  # N, the gripper accelerating under it
    drive = axial + inertial

    if not g.sliding:
        if abs(drive) <= static or (g.u_mm <= 0.0 and drive < 0):
            g.friction_n = drive if abs(drive) <= static else static * math.copysign(1, drive)
            g.u_speed_mm_s = 0.0
            return
        g.sliding = True
        g.u_speed_mm_s = 0.0
    direction = math.copysign(1.0, g.u_speed_mm_s if g.u_speed_mm_s else drive)
    coulomb = kinetic * direction
    # implicit in the viscous term: its time constant (m/c ≈ 0.25 ms) is below the step
    damping = SILICONE_DAMPING_N_S_PER_MM * 1000.0 / m * dt  # dimensionless
    new_speed = (g.u_speed_mm_s + (drive - coulomb) / m * 1000.0 * dt) / (1.0 + damping)
    friction = coulomb + SILICONE_DAMPING_N_S_PER_MM * new_speed
    if new_speed * direction <= 0.0:
        # the relative motion stopped within the step: static friction catches it
        g.sliding = False
        g.u_speed_mm_s = 0.0
        g.friction_n = friction
        return
    g.u_speed_mm_s = new_speed
    g.u_mm += new_speed * dt
    g.friction_n = friction
    if g.u_mm < 0.0:  # against the palm
        g.u_mm, g.u_speed_mm_s, g.sliding = 0.0, 0.0, False
    if g.u_mm >= g.exit_mm:
        g.in_grasp = False
        g.snaps.append(Snap(t_ns, abs(g.friction_n) + tension))
        g.tension_n = g.friction_n = g.normal_n = 0.0
        g.u_speed_mm_s = 0.0


def release_anchor(g: GraspState, t_ns: int) -> None:
    """The magnet lets go of the string: the fruit is picked if still held."""
    if g.anchored:
        g.anchored = False
        g.released_at_ns = t_ns
        g.snaps.append(Snap(t_ns, g.tension_n))
