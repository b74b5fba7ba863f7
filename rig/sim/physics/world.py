"""One seeded physical state that couples every simulated device.

The world advances in fixed 1 ms steps on a virtual clock; only the thread that owns the
clock (the runner's) advances it, so a seed gives the same samples every time. Devices
register as emitters with a period; each is called at its own sample times with the
state of the step that contains them.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rig.config import RigConfig
from rig.sim.physics import grasp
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

    def next_ns(self) -> int:
        return self.origin_ns + round(self.count * self.period_ns)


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
        self.valve_on = False
        self.magnet_on = True
        self.grasp: grasp.GraspState | None = None
        self.trial_index = 0
        self.noise = np.random.default_rng([seed, 0])
        self._emitters: list[_Emitter] = []
        self._next_emit_ns = None
        self._external: tuple | None = None  # (start xyz, end xyz, t0, span) of a driven move

    # --- devices register here -------------------------------------------------------

    def add_emitter(self, rate_hz: float, emit: Callable[[int], None]) -> None:
        """Call `emit(t_ns)` at `rate_hz`, phase-locked to the world's start."""
        self._emitters.append(_Emitter(1e9 / rate_hz, emit, self.t_ns))
        self._next_emit_ns = min(e.next_ns() for e in self._emitters)

    # --- commands from the simulated devices -----------------------------------------

    def start_motion(self, trajectory: Trajectory) -> None:
        self.trajectory = trajectory
        self.trajectory_start_ns = self.t_ns
        self.arm_stopped = False

    def stop_motion(self) -> None:
        self.arm_stopped = True
        self.trajectory = None
        self.commanded = self.commanded.with_position(self.gripper)

    @property
    def arm_moving(self) -> bool:
        return self.trajectory is not None

    def seat(self, specimen: Specimen, on_magnet: bool, trial_index: int) -> None:
        """An operator seats a fresh tomato between the open fingers."""
        self.grasp = grasp.seat(specimen, tuple(self.gripper), on_magnet)
        self.magnet_on = True
        self.trial_index = trial_index
        # noise per trial: a re-run of trial k draws exactly what the first run drew
        self.noise = np.random.default_rng([self.seed, trial_index])

    def unseat(self) -> None:
        self.grasp = None

    def set_magnet(self, on: bool) -> None:
        self.magnet_on = on
        if not on and self.grasp is not None and self.grasp.on_magnet:
            grasp.release_anchor(self.grasp, self.t_ns)

    # --- time ------------------------------------------------------------------------

    def advance_to(self, t_ns: int) -> None:
        """Integrate to `t_ns`, emitting every sample that falls on the way."""
        while self.t_ns + STEP_NS <= t_ns:
            self._step()

    def advance_following(self, t_ns: int, gripper_mm) -> None:
        """Integrate to `t_ns` while something outside (a fake controller) moves the gripper.

        The gripper goes in a straight line from where it is to `gripper_mm`, so the
        IMUs see the arm's real velocity rather than a jump every sample.
        """
        if t_ns <= self.t_ns:
            return
        self._external = (
            self.gripper.copy(),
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
        if self.grasp is not None:
            grasp.step(
                self.grasp, self.gripper, float(self.gripper_accel[0]), self.valve_on, STEP_S, t
            )
        self.t_ns = t
        if self._next_emit_ns is not None and t >= self._next_emit_ns:
            for e in self._emitters:
                while e.next_ns() <= t:
                    sample_ns = e.next_ns()
                    e.count += 1
                    e.emit(sample_ns)
            self._next_emit_ns = min(e.next_ns() for e in self._emitters)

    # --- what the sensors see --------------------------------------------------------

    @property
    def pose(self) -> Pose:
        return self.commanded.with_position(self.gripper)
