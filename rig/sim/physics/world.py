"""One seeded physical state that couples every simulated device.

The world advances in fixed 1 ms steps on a virtual clock; only the thread that owns the
clock (the runner's) advances it, so a seed gives the same samples every time. Devices
register as emitters with a period; each is called at its own sample times with the
state of the step that contains them.

Two profiles (`[sim] profile`): `realistic` (the default) integrates the fruit on
shearing pads with creep, stick-slip, rotation and settling (`contact`), on a string or
a plant (`plant`), held by compliant fingers on a vibrating arm (`gripper`), in a lab
whose temperature, infrared and light vary by session (`environment`); `ideal` is the
first, clean world (`grasp`), kept byte for byte.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rig.config import RigConfig
from rig.sim.physics import grasp
from rig.sim.physics.contact import FruitInGrasp
from rig.sim.physics.environment import Environment
from rig.sim.physics.gripper import Gripper
from rig.sim.physics.specimen import Specimen
from trajectories import Pose, Trajectory

STEP_NS = 1_000_000
STEP_S = STEP_NS / 1e9


@dataclass
class _Emitter:
    period_ns: float
    emit: Callable[[int], None]
    origin_ns: int
    count: int = 0
    next: int = 0  # the next sample's time, origin + round(count * period)

    def __post_init__(self) -> None:
        self.next = self.origin_ns + round(self.count * self.period_ns)

    def next_ns(self) -> int:
        return self.next

    def fire(self) -> None:
        """Emit the sample due at `next` and move on to the one after it."""
        sample_ns = self.next
        self.count += 1
        self.next = self.origin_ns + round(self.count * self.period_ns)
        self.emit(sample_ns)


class SimWorld:
    """The simulated rig's physics: arm, valve, magnet, string, fruit, on one clock."""

    def __init__(self, config: RigConfig, seed: int, start_ns: int = 0) -> None:
        self.config = config
        self.seed = seed
        self.t_ns = start_ns  # a resumed session's clock goes on after its last recording
        home = config.motion.home.to_pose()
        self.gripper = home.position.copy()
        self.gripper_velocity = np.zeros(3)
        self.gripper_accel = np.zeros(3)
        self.commanded = home
        self.orientation = home
        self.trajectory: Trajectory | None = None
        self.trajectory_start_ns = start_ns
        self.arm_stopped = False
        self._valve_on = False
        # a pressure regulator's setting, fraction of the working pressure (1.0 without one)
        self._pressure_setting = 1.0
        self.magnet_on = True
        self.grasp: grasp.GraspState | FruitInGrasp | None = None
        self.trial_index = 0
        self.noise = np.random.default_rng([seed, 0])
        self._emitters: list[_Emitter] = []
        self._next_emit_ns: int | None = None
        self._external: tuple | None = None  # (start xyz, end xyz, t0, span) of a driven move
        self.realistic = config.sim.realistic
        # called with the hand's mechanics (every 2 ms) after the physics: a sensor's own
        # fast internals (the IMUs' low-pass) that sample between their output samples
        self.fast_hooks: list[Callable[[float], None]] = []
        if self.realistic:
            sim = config.sim
            # the rig's parts are the rig's: the same for every session seed
            self.parts_seed = sim.rig_seed
            self.environment = Environment(sim, np.random.default_rng([seed, 2_000_001]))
            self.hand = Gripper(
                sim,
                np.random.default_rng([sim.rig_seed, 1]),
                np.random.default_rng([seed, 2_000_002]),
            )
            self._pos = [float(v) for v in self.gripper]
            self._vel = [0.0, 0.0, 0.0]
            self.accel = [0.0, 0.0, 0.0]  # rigid motion of the gripper, mm/s²
            self.speed_mm_s = 0.0
            self._traj_pos: list[list[float]] = []  # the trajectory's positions, 1 ms apart

    # --- devices register here -------------------------------------------------------

    def add_emitter(self, rate_hz: float, emit: Callable[[int], None]) -> None:
        """Call `emit(t_ns)` at `rate_hz`, phase-locked to the world's start."""
        self._emitters.append(_Emitter(1e9 / rate_hz, emit, self.t_ns))
        self._next_emit_ns = min(e.next for e in self._emitters)

    # --- commands from the simulated devices -----------------------------------------

    @property
    def valve_on(self) -> bool:
        return self._valve_on

    @valve_on.setter
    def valve_on(self, on: bool) -> None:
        self._valve_on = on
        if self.realistic:
            self.hand.set_valve(on)

    @property
    def pressure_setting(self) -> float:
        return self._pressure_setting

    @pressure_setting.setter
    def pressure_setting(self, fraction: float) -> None:
        self._pressure_setting = fraction
        if self.realistic:
            self.hand.setting = fraction

    def start_motion(self, trajectory: Trajectory) -> None:
        self.trajectory = trajectory
        self.trajectory_start_ns = self.t_ns
        self.arm_stopped = False
        if self.realistic:
            self._traj_pos = trajectory.positions.tolist()

    def stop_motion(self) -> None:
        self.arm_stopped = True
        self.trajectory = None
        if self.realistic:
            self.gripper = np.array(self._pos)
        self.commanded = self.commanded.with_position(self.gripper)

    @property
    def arm_moving(self) -> bool:
        return self.trajectory is not None

    def seat(self, specimen: Specimen, on_magnet: bool, trial_index: int) -> None:
        """An operator seats a fresh tomato between the open fingers.

        In the realistic world the specimen's own `mount` (plant, or a drawn fixed point
        or magnet) wins over `on_magnet`, which is the protocol's choice.
        """
        mount = getattr(specimen, "mount", "protocol")
        if mount == "protocol":
            mount = "magnet" if on_magnet else "fixed"
        self.seat_on(specimen, mount, trial_index)

    def seat_on(self, specimen, mount: str, trial_index: int) -> None:
        """Seat `specimen` with its string on the fixed point, the magnet, or a plant."""
        if mount not in ("fixed", "magnet", "plant"):
            raise ValueError(f"mount must be fixed, magnet or plant, not {mount!r}")
        self.magnet_on = True
        self.trial_index = trial_index
        # noise per trial: a re-run of trial k draws exactly what the first run drew
        self.noise = np.random.default_rng([self.seed, trial_index])
        if not self.realistic:
            if mount == "plant":
                raise ValueError("the ideal world has no plant; use [sim] profile = realistic")
            self.grasp = grasp.seat(specimen, tuple(self.gripper), mount == "magnet")
            return
        self.grasp = FruitInGrasp(specimen, self.config.sim, self._pos, mount)

    def unseat(self) -> None:
        self.grasp = None

    def set_magnet(self, on: bool) -> None:
        self.magnet_on = on
        g = self.grasp  # a FruitInGrasp in the realistic world, a GraspState in the ideal one
        if not on and g is not None and g.on_magnet:
            if isinstance(g, FruitInGrasp):
                g.release_anchor(self.t_ns)
            else:
                grasp.release_anchor(g, self.t_ns)

    # --- time ------------------------------------------------------------------------

    def advance_to(self, t_ns: int) -> None:
        """Integrate to `t_ns`, emitting every sample that falls on the way."""
        step = self._step_realistic if self.realistic else self._step
        while self.t_ns + STEP_NS <= t_ns:
            step()

    def advance_following(self, t_ns: int, gripper_mm) -> None:
        """Integrate to `t_ns` while something outside (a fake controller) moves the gripper.

        The gripper goes in a straight line from where it is to `gripper_mm`, so the
        IMUs see the arm's real velocity rather than a jump every sample.
        """
        if t_ns <= self.t_ns:
            return
        self._external = (
            np.array(self._pos) if self.realistic else self.gripper.copy(),
            np.asarray(gripper_mm, float),
            self.t_ns,
            t_ns - self.t_ns,
        )
        try:
            self.advance_to(t_ns)
        finally:
            self._external = None

    def _step(self) -> None:
        t = self.t_ns + STEP_NS
        previous = self.gripper
        if self._external is not None:
            start, end, t0, span = self._external
            self.gripper = start + (end - start) * min(1.0, (t - t0) / span)
        elif self.trajectory is not None:
            elapsed = (t - self.trajectory_start_ns) / 1e9
            pose = self.trajectory.pose_at(elapsed)
            self.gripper = pose.position
            self.commanded = pose
            if elapsed >= self.trajectory.duration_s:
                self.trajectory = None
        velocity = (self.gripper - previous) / STEP_S
        self.gripper_accel = (velocity - self.gripper_velocity) / STEP_S
        self.gripper_velocity = velocity
        if isinstance(self.grasp, grasp.GraspState):  # the ideal world's
            grasp.step(
                self.grasp,
                self.gripper,
                float(self.gripper_accel[0]),
                self.valve_on,
                STEP_S,
                t,
                self.pressure_setting,
            )
        self.t_ns = t
        if self._next_emit_ns is not None and t >= self._next_emit_ns:
            for e in self._emitters:
                while e.next <= t:
                    e.fire()
            self._next_emit_ns = min(e.next for e in self._emitters)

    def _step_realistic(self) -> None:
        t = self.t_ns + STEP_NS
        prev = self._pos
        if self._external is not None:
            start, end, t0, span = self._external
            f = min(1.0, (t - t0) / span)
            pos = [float(start[i] + (end[i] - start[i]) * f) for i in range(3)]
        elif self.trajectory is not None:
            elapsed = (t - self.trajectory_start_ns) / 1e9
            path = self._traj_pos
            pos = path[min(max(int(round(elapsed / STEP_S)), 0), len(path) - 1)]
            if elapsed >= self.trajectory.duration_s:
                self.commanded = self.trajectory.end
                self.trajectory = None
        else:
            pos = prev
        v0, v1, v2 = (
            (pos[0] - prev[0]) * 1000.0,
            (pos[1] - prev[1]) * 1000.0,
            (pos[2] - prev[2]) * 1000.0,
        )
        old = self._vel
        self.accel = [(v0 - old[0]) * 1000.0, (v1 - old[1]) * 1000.0, (v2 - old[2]) * 1000.0]
        self._pos, self._vel = pos, [v0, v1, v2]
        self.speed_mm_s = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        vel = self._vel
        g = self.grasp
        hand = self.hand
        if isinstance(g, FruitInGrasp):  # the realistic world's
            g.step(pos, vel, self.accel, hand.pressure, STEP_S, t)
            held = g.free_pos is None
            between = g.specimen.diameter_mm if held else None
            carried = g.friction_n
            # what the fingers carry downwards: the fruit's weight, less the string's lift
            vertical = (g.specimen.mass_g * 0.00981 - g.lift_n) if held else 0.0
        else:
            between, carried, vertical = None, 0.0, 0.0
        self.t_ns = t
        if hand.step(STEP_S, self.speed_mm_s, self.accel, carried, between, pos[0], vertical):
            for hook in self.fast_hooks:
                hook(2 * STEP_S)
        if self._next_emit_ns is not None and t >= self._next_emit_ns:
            self.gripper = np.array(pos)
            if self.trajectory is not None:
                self.commanded = self.trajectory.end.with_position(pos)
            for e in self._emitters:
                while e.next <= t:
                    e.fire()
            self._next_emit_ns = min(e.next for e in self._emitters)

    # --- what the sensors see --------------------------------------------------------

    @property
    def pose(self) -> Pose:
        return self.commanded.with_position(self.gripper)
