"""The trial runner: a plain state machine, the same for the simulated and the real rig.

It runs in a worker thread. Other threads talk to it only through `request_release`,
`request_stop` and `request_pause`, which it serves every 10 ms of session time.
"""

import queue
from collections.abc import Callable
from dataclasses import dataclass, field

from acquisition import RecorderStats, Session, TrialRecorder, channel_for_stream, events_channel
from protocols.outcome import TrialTally
from protocols.schedule import Schedule, ScheduledTrial
from protocols.spec import TrialSpec
from rig.assembly import Rig
from rig.errors import RigError
from rig.samples import Event, Sample

TICK_NS = 10_000_000

Observer = Callable[[dict], None]


class RunStopped(RigError):
    """The run was stopped on request (operator, Ctrl-C, SIGTERM)."""


@dataclass
class TrialResult:
    index: int
    status: str  # complete | aborted
    result: str  # final true state, or "unlabelled"
    slipped: bool
    duration_s: float
    stats: RecorderStats
    gaps: int
    release_ns: int | None = None
    notes: dict = field(default_factory=dict)


class TrialRunner:
    """Runs a schedule's trials on a connected rig, one MCAP file each."""

    def __init__(
        self,
        rig: Rig,
        spec: TrialSpec,
        schedule: Schedule,
        session: Session,
        observers: list[Observer] = (),
        first_trial: int = 1,
    ) -> None:
        self.rig = rig
        self.spec = spec
        self.schedule = schedule
        self.session = session
        self.observers = list(observers)
        self.first_trial = first_trial
        self.results: list[TrialResult] = []
        self.phase = "idle"
        self.trial_index = 0
        self._commands: queue.SimpleQueue = queue.SimpleQueue()
        self._recorder: TrialRecorder | None = None
        self._release_ns: int | None = None
        self._stop_reason: str | None = None
        self._trial_start_ns = 0
        if rig.operator is not None:
            rig.operator.press_release = self.request_release

    # --- commands from other threads -------------------------------------------------

    def request_release(self, source: str = "console") -> None:
        self._commands.put(("release", source))

    def request_stop(self, reason: str) -> None:
        self._stop_reason = self._stop_reason or reason
        self._commands.put(("stop", reason))

    # --- the run ---------------------------------------------------------------------

    def run(self) -> list[TrialResult]:
        """Run every remaining trial; the rig is left stopped and safe however this ends."""
        journal = self.session.journal
        try:
            self._home()
            for trial in self.schedule.trials[self.first_trial - 1 :]:
                self.results.append(self._run_trial(trial))
            journal.append("session_finished", trials=len(self.results))
            self._notify(type="session_finished")
            return self.results
        except BaseException as e:
            problems = self.rig.safe_stop()
            reason = self._stop_reason or f"{type(e).__name__}: {e}"
            journal.append(
                "session_stopped",
                trial=self.trial_index,
                reason=reason,
                safe_stop_problems=problems,
            )
            raise
        finally:
            self.phase = "idle"

    def _home(self) -> None:
        self._set_phase("homing")
        home = self.rig.config.motion.home.to_pose()
        pose = self.rig.arm.pose()
        if (
            max(abs(a - b) for a, b in zip(pose.as_list()[:3], home.as_list()[:3], strict=True))
            > 0.5
        ):
            from trajectories import plan_line

            cfg = self.rig.config.motion
            self._move(plan_line(pose, home, cfg.return_speed_mm_s, cfg.return_acceleration_mm_s2))

    def _run_trial(self, trial: ScheduledTrial) -> TrialResult:
        rig, timing, journal = self.rig, self.rig.config.trial, self.session.journal
        self.trial_index = trial.index
        self._release_ns = None
        path = self.session.trial_path(trial.index)
        self._set_phase("seating")
        if rig.operator is not None:
            rig.operator.seat(trial.index, self.spec.string_on_magnet)
        rig.magnet.engage()
        streams = rig.streams
        tally = TrialTally()
        recorder = TrialRecorder(
            path,
            [channel_for_stream(s) for s in streams] + [events_channel()],
            metadata=self._trial_metadata(trial),
            attachments={"rig.toml": self.session.record.get("rig_text", "").encode()},
            compression=rig.config.recording.compression,
            chunk_size=rig.config.recording.chunk_size,
            fsync_interval_s=rig.config.recording.fsync_interval_s,
            block_when_full=rig.simulated and not getattr(rig.clock, "realtime", False),
        ).start()
        self._recorder = recorder
        journal.append(
            "trial_started",
            trial=trial.index,
            file=path.name + ".partial",
            session_time_ns=rig.clock.now_ns(),
        )
        unsubscribe = []
        for s in streams:
            unsubscribe.append(s.subscribe(recorder.put))
            unsubscribe.append(s.subscribe(tally))
        self._trial_start_ns = rig.clock.now_ns()
        status, reason = "complete", ""
        try:
            self._event("recording_started", trial=trial.index)
            self._set_phase("closing")
            rig.valve.engage()
            self._event("gripper_closed")
            self._wait(timing.close_s)
            self._set_phase("pulling")
            self._event("pull_started", speed_mm_s=trial.pull.speed_mm_s)
            self._move(trial.pull_trajectory)
            self._event("pull_finished")
            self._set_phase("post_roll")
            self._wait(timing.post_roll_s)
            self._event("recording_stopped")
        except RunStopped as e:
            status, reason = "aborted", str(e)
            self._event("trial_aborted", reason=reason)
        finally:
            for u in unsubscribe:
                u()
            duration = (rig.clock.now_ns() - self._trial_start_ns) / 1e9
            outcome = {
                "status": status,
                "reason": reason,
                "result": tally.result() if status == "complete" else "aborted",
                "slipped": str(tally.slipped).lower(),
                "truth_states": ",".join(tally.truth_states),
                "sequence_gaps": str(tally.sequence_gaps),
                "duration_s": f"{duration:.3f}",
                "release_time_ns": str(self._release_ns) if self._release_ns else "",
            }
            self._recorder = None
            stats = recorder.finish(outcome)
        result = TrialResult(
            trial.index,
            status,
            outcome["result"],
            tally.slipped,
            duration,
            stats,
            tally.sequence_gaps,
            self._release_ns,
        )
        kind = "trial_finished" if status == "complete" else "trial_aborted"
        journal.append(
            kind,
            trial=trial.index,
            file=path.name,
            sha256=stats.sha256,
            result=result.result,
            slipped=result.slipped,
            reason=reason,
            messages=stats.messages,
            dropped=stats.dropped,
        )
        self._notify(type="trial_finished", trial=trial.index, result=result)
        if status == "aborted":
            raise RunStopped(reason)
        self._set_phase("returning")
        rig.valve.release()
        self._wait(timing.open_s)
        self._move(trial.return_trajectory)
        if rig.operator is not None:
            rig.operator.unseat()
        return result

    # --- steps -----------------------------------------------------------------------

    def _move(self, trajectory) -> None:
        self.rig.arm.move(trajectory)
        while self.rig.arm.is_moving:
            self._tick()

    def _wait(self, seconds: float) -> None:
        end = self.rig.clock.now_ns() + int(seconds * 1e9)
        while self.rig.clock.now_ns() < end:
            self._tick(end)

    def _tick(self, until_ns: int | None = None) -> None:
        clock = self.rig.clock
        target = clock.now_ns() + TICK_NS
        clock.sleep_until(target if until_ns is None else min(target, until_ns))
        while True:
            try:
                command, arg = self._commands.get_nowait()
            except queue.Empty:
                return
            if command == "stop":
                self.rig.arm.stop()
                self.rig.safe_stop()
                raise RunStopped(arg)
            if command == "release":
                self._release(arg)

    def _release(self, source: str) -> None:
        if not self.spec.release_allowed:
            self._event(
                "release_refused",
                source=source,
                reason=f"the {self.spec.name} protocol has no release",
            )
            return
        if self.phase not in ("pulling", "post_roll"):
            self._event(
                "release_refused",
                source=source,
                reason=f"release works only while pulling, not while {self.phase}",
            )
            return
        if self._release_ns is not None:
            return
        self.rig.magnet.release()
        self._release_ns = self.rig.clock.now_ns()
        self._event("release_fired", source=source)

    # --- reporting -------------------------------------------------------------------

    def _event(self, kind: str, **detail) -> None:
        t = self.rig.clock.now_ns()
        source = str(detail.pop("source", "runner"))
        event = Event(kind=kind, detail=detail, source=source)
        if self._recorder is not None:
            self._recorder.put(Sample("/events", t, t, event))
        self._notify(type="event", kind=kind, detail=detail)

    def _set_phase(self, phase: str) -> None:
        self.phase = phase
        if self._recorder is not None:
            self._recorder.flush()
        self._notify(type="phase", trial=self.trial_index, phase=phase)

    def _notify(self, **update) -> None:
        for observer in self.observers:
            observer(update)

    def _trial_metadata(self, trial: ScheduledTrial) -> dict[str, str]:
        meta = {
            "trial": str(trial.index),
            "protocol": self.spec.name,
            "session_uid": self.session.record["uid"],
            "seed": str(self.schedule.seed),
            "planner": trial.pull_trajectory.planner,
            "start_pose": ",".join(f"{v:g}" for v in trial.pull_trajectory.start.as_list()),
            "target_pose": ",".join(f"{v:g}" for v in trial.pull_trajectory.end.as_list()),
            "duration_s": f"{trial.pull_trajectory.duration_s:.4f}",
        }
        meta.update({k: f"{v:g}" for k, v in trial.pull.as_dict().items()})
        if trial.specimen:
            meta.update({f"specimen.{k}": f"{v:g}" for k, v in trial.specimen.items()})
        return meta
