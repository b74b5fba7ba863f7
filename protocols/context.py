"""What a plan may touch during one trial: the steps of a trial, and what the rig is doing.

A plan is a function over a `TrialContext`. It never holds the rig, the recorder or the
journal: every step here goes through the runner, which keeps the 10 ms ticks (serving
the operator's requests and checking every device and the recording on each), the
journal, the recording's lifecycle and the safe stop. Every motion goes through the
arm's one workspace and speed check. A step may raise:

- `StopRequested` when the operator (or Ctrl-C, SIGTERM) stopped the trial: the arm is
  already stopped and the outputs safe. It is not an `Exception`, so a plan's own
  `except Exception` cannot swallow it; let it pass.
- any `RigError` for a device fault, a motion outside the workspace, a stalled stream.
  Inside `recording()` the trial is then aborted and its file finished; the runner
  stops the session safely.
"""

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

from protocols.results import TrialResult
from protocols.schedule import ScheduledTrial
from rig.config import CorrectionConfig, TrialTimingConfig
from rig.samples import Sample
from trajectories import Pose, Trajectory, plan_line

if TYPE_CHECKING:
    from protocols.live import Decision
    from protocols.runner import TrialRunner


class StopRequested(BaseException):  # noqa: N818 - a request, like KeyboardInterrupt
    """The operator stopped the trial; the arm is stopped and the outputs are safe."""

    def __init__(self, reason: str, ask: bool) -> None:
        super().__init__(reason)
        self.reason, self.ask = reason, ask


class TrialContext:
    """One attempt at one trial, as its plan sees it.

    Attributes:
        trial: the scheduled trial: `index`, the drawn `pull`, the planned
            `pull_trajectory` and `return_trajectory`, the simulated `specimen`.
        attempt: 1 for the first attempt at this trial, n for its n-th re-run.
        timing: the rig file's `[trial]` times (close_s, post_roll_s, open_s).
        result: what the recording added up to, once `recording()` has ended.
    """

    def __init__(self, runner: "TrialRunner", trial: ScheduledTrial, attempt: int) -> None:
        self._runner = runner
        self.trial = trial
        self.attempt = attempt
        self.timing: TrialTimingConfig = runner.rig.config.trial
        self.result: TrialResult | None = None

    # --- the steps of a trial --------------------------------------------------------

    def seat(self) -> None:
        """The operator seats the tomato, its string on the protocol's mount (magnet held)."""
        self._runner.seat(self.trial)

    def teach(self) -> None:
        """The operator brings the gripper to a fruit on a plant (free-drive) and confirms;
        from then on the trial's pull starts there (checked against the workspace first)."""
        self.trial = self._runner.teach(self.trial)

    @contextmanager
    def recording(self) -> Iterator[None]:
        """Record the trial's file: every stream, /events, and the outcome when it ends.

        The file is finished however the block ends; a stop or a fault inside it aborts
        the trial (the file says why) and propagates once the file is safe.
        """
        if self.result is not None or self._runner.recording_now:
            raise RuntimeError("a plan records its trial once, in one `with trial.recording()`")
        with self._runner.record(self):
            yield

    def close_gripper(self) -> None:
        """Close the fingers on the tomato and let the pressure settle (`[trial] close_s`);
        at the grip drawn for the trial, where its protocol draws one."""
        self.phase("closing")
        grip = self._runner.set_grip(self.trial)
        self._runner.rig.valve.engage()
        self.event("gripper_closed", **({} if grip is None else {"grip_fraction": grip}))
        self.wait(self.timing.close_s)

    def pull(self, until: Callable[[], bool] | None = None) -> bool:
        """Pull along the planned trajectory; return when it ends, or as soon as `until()`.

        Returns True if `until` came true first: the arm is then still moving, and the
        plan decides (`stop_arm`, `slow_pull`, or `finish_pull` to let it go on).
        """
        self.start_pull()
        return self.finish_pull(until)

    def start_pull(self, trajectory: Trajectory | None = None) -> None:
        """Start the pull (the planned one by default) and return at once."""
        trajectory = trajectory or self.trial.pull_trajectory
        self.phase("pulling")
        self.event("pull_started", speed_mm_s=self.trial.pull.speed_mm_s)
        self.start_move(trajectory)

    def finish_pull(self, until: Callable[[], bool] | None = None) -> bool:
        """Wait for the pull to end (True, early, if `until()` comes true first)."""
        if self.wait_while_moving(until):
            return True
        self.event("pull_finished")
        return False

    def post_roll(self) -> None:
        """Keep recording a little after the pull (`[trial] post_roll_s`)."""
        self.phase("post_roll")
        self.wait(self.timing.post_roll_s)

    def open_gripper(self) -> None:
        """Open the fingers and let them open (`[trial] open_s`)."""
        self.phase("returning")
        self._runner.rig.valve.release()
        self.wait(self.timing.open_s)

    def return_home(self) -> None:
        """Move back to the home pose: the planned return if the pull ended where planned."""
        self._runner.go_home(planned=self.trial.return_trajectory)

    # --- reacting during a pull ------------------------------------------------------

    def stop_arm(self, reason: str) -> None:
        """Stop the motion now (a controlled stop of the plan's own, not a safe stop)."""
        self._runner.rig.arm.stop()
        self.event("arm_stopped", reason=reason)
        self.wait_while_moving()

    def slow_pull(self, speed_mm_s: float) -> None:
        """Go on towards the pull's target from where the arm is, at `speed_mm_s`."""
        target = self.trial.pull_trajectory.end
        if self.arm_moving:
            self._runner.rig.arm.stop()
            self.wait_while_moving()
        motion = self._runner.rig.config.pull
        line = plan_line(self.pose(), target, speed_mm_s, motion.acceleration_mm_s2)
        self.event("pull_slowed", speed_mm_s=speed_mm_s)
        self.start_move(line)

    def fire_release(self) -> None:
        """Fire the release magnet now (refused, on /events, where the protocol has none)."""
        self._runner.release("plan")

    # --- the live grasp state and corrective actions ----------------------------------

    @property
    def correction(self) -> CorrectionConfig:
        """The rig file's `[correction]`: what a corrective plan may do, and when."""
        return self._runner.rig.config.correction

    @property
    def has_classifier(self) -> bool:
        """Whether an online classifier runs (`rig run --classifier`)."""
        return self._runner.live is not None

    def grasp_state(self) -> "Decision | None":
        """The online classifier's newest decision, while it is fresh and the classifier
        healthy; None otherwise (no classifier, a failed or lagging one: go on uncorrected).
        """
        return self._runner.grasp_state()

    def back_off(self, mm: float, decision: "Decision") -> None:
        """Stop, and move `mm` back along the pull from where the arm is (checked first)."""
        start, end = self.trial.pull_trajectory.start, self.trial.pull_trajectory.end
        here = self.pose()
        a, b = start.as_list(), end.as_list()
        d = [q - p for p, q in zip(a[:3], b[:3], strict=True)]
        length = sum(v * v for v in d) ** 0.5 or 1.0
        back = [h - mm * v / length for h, v in zip(here.as_list()[:3], d, strict=True)]
        target = Pose(*back, *here.as_list()[3:])
        motion = self._runner.rig.config.pull
        line = plan_line(here, target, self.trial.pull.speed_mm_s, motion.acceleration_mm_s2)
        self._runner.rig.arm.stop()
        self._runner.corrective("back_off", decision, mm=mm)
        self.wait_while_moving()
        self.move(line)

    def pause_pull(self, seconds: float, decision: "Decision") -> None:
        """Stop the pull and hold the arm still for `seconds`."""
        self._runner.rig.arm.stop()
        self._runner.corrective("pause", decision, seconds=seconds)
        self.wait_while_moving()
        self.wait(seconds)

    def raise_grip(self, fraction: float, decision: "Decision") -> bool:
        """Set the gripper's pressure regulator to `fraction` of full supply (False where
        the rig has none)."""
        if not self._runner.raise_grip(fraction):
            return False
        self._runner.corrective("raise_grip", decision, fraction=fraction)
        return True

    def correct_slip(self, decision: "Decision") -> None:
        """On slip: what the rig file's `[correction] actions` allow, in order, then pull on
        (slower, where `slow` is one of them)."""
        cfg = self._runner.rig.config.correction
        speed = self.trial.pull.speed_mm_s
        for action in cfg.actions:
            if action == "raise_grip":
                self.raise_grip(cfg.raise_grip_fraction, decision)
            elif action == "back_off":
                self.back_off(cfg.back_off_mm, decision)
            elif action == "pause":
                self.pause_pull(cfg.pause_s, decision)
            elif action == "slow":
                speed = speed * cfg.slow_factor
                if self.arm_moving:
                    self._runner.rig.arm.stop()
                self._runner.corrective("slow", decision, speed_mm_s=round(speed, 3))
        self.slow_pull(speed)

    def end_pull(self, decision: "Decision", why: str) -> None:
        """Stop pulling at once because of `decision` (a pick or a failed grasp)."""
        self._runner.rig.arm.stop()
        self._runner.corrective("stop", decision, reason=why)
        self.wait_while_moving()

    # --- building blocks -------------------------------------------------------------

    def phase(self, name: str) -> None:
        """Name what the trial is doing now: on the console, and a flush of the file."""
        self._runner.set_phase(name)

    def event(self, kind: str, **detail: str | float | int | bool) -> None:
        """Write an event on /events (while recording; the console sees it always)."""
        self._runner.event(kind, detail)

    def wait(self, seconds: float) -> None:
        """Let `seconds` of session time pass, ticking."""
        self._runner.wait(seconds)

    def wait_until(self, condition: Callable[[], bool], timeout_s: float) -> bool:
        """Tick until `condition()` (True) or `timeout_s` of session time (False)."""
        return self._runner.wait_until(condition, timeout_s)

    def move(self, trajectory: Trajectory) -> None:
        """Follow `trajectory` to its end (checked against the workspace first)."""
        self.start_move(trajectory)
        self.wait_while_moving()

    def start_move(self, trajectory: Trajectory) -> None:
        """Start following `trajectory` (checked against the workspace first); return at once."""
        self._runner.rig.arm.move(trajectory)

    def wait_while_moving(self, until: Callable[[], bool] | None = None) -> bool:
        """Tick while the arm moves; True as soon as `until()` is, False when it stopped."""
        return self._runner.wait_while_moving(until)

    @property
    def arm_moving(self) -> bool:
        return self._runner.rig.arm.is_moving

    def pose(self) -> Pose:
        """The arm's measured TCP pose (mm, degrees)."""
        return self._runner.rig.arm.pose()

    def now_ns(self) -> int:
        """The session clock."""
        return self._runner.rig.clock.now_ns()

    def latest(self, topic: str) -> Sample | None:
        """The newest sample of `topic` while recording (None before the first)."""
        return self._runner.latest(topic)
