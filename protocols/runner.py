"""The trial runner: a plain state machine, the same for the simulated and the real rig.

It runs in a worker thread. Other threads (the console, the headless view, signal
handlers) talk to it only through its `request_*`, `mark`, `declare_specimen`,
`confirm_seated` and `answer` methods, which put commands on a queue that it serves
every 10 ms of session time. It tells observers what happens with dict updates whose
`type` is one of: phase, trial_started, event, notice, prompt, question,
trial_finished, session_finished, session_stopped. Observers run on the runner's
thread and must return at once.
"""

import queue
import shutil
import time
import traceback

from acquisition import Session, TrialRecorder
from acquisition.session import parse_trial_name
from protocols.commands import RunnerCommands
from protocols.health import HealthCheck, RecordingSink
from protocols.recording import TrialRecording, trial_metadata
from protocols.results import CHOICES, RunFault, RunStopped, TrialResult, describe
from protocols.schedule import Schedule, ScheduledTrial
from protocols.spec import TrialSpec
from rig.assembly import Rig
from rig.errors import RigError
from rig.samples import Event, Sample

TICK_NS = 10_000_000
IDLE_POLL_S = 0.05  # how often a runner on unpaced virtual time looks for a person's answer

__all__ = ["RunFault", "RunStopped", "TrialResult", "TrialRunner"]


class _Stop(Exception):
    """A stop command, raised out of the tick that served it."""

    def __init__(self, reason: str, ask: bool) -> None:
        super().__init__(reason)
        self.reason, self.ask = reason, ask


class TrialRunner(RunnerCommands):
    """Runs a schedule's trials on a connected rig, one MCAP file per attempt.

    `trials` are the indices still to run (all of them by default). With `interactive`
    (a console is attached) a stop or a failed quality gate asks the operator whether to
    re-run, go on or end; otherwise a stop ends the run and a failed gate is journalled.
    With `auto_release`, the simulated operator presses release; with `confirm_seating`
    (default: no simulated operator, i.e. the real rig) each trial waits for a person to
    seat the tomato and confirm.
    """

    def __init__(
        self,
        rig: Rig,
        spec: TrialSpec,
        schedule: Schedule,
        session: Session,
        observers=(),
        trials: list[int] | None = None,
        interactive: bool = False,
        auto_release: bool = True,
        confirm_seating: bool | None = None,
    ) -> None:
        self.rig = rig
        self.spec = spec
        self.schedule = schedule
        self.session = session
        self.observers = list(observers)
        self.trials = list(trials) if trials is not None else [t.index for t in schedule.trials]
        self.interactive = interactive
        self.confirm_seating = rig.person is None if confirm_seating is None else confirm_seating
        self.results: list[TrialResult] = []
        self.phase = "idle"
        self.trial_index = 0
        self.qa = rig.config.qa
        RunnerCommands.__init__(self)
        self._health = HealthCheck(rig, self.qa.stall_timeout_s)
        # unpaced virtual time: waiting for a person must not spin the simulated world
        self._virtual = not rig.clock.runs_by_itself
        self._recorder: TrialRecorder | None = None
        self._sink: RecordingSink | None = None
        self._release_ns: int | None = None
        self._trial_start_ns = 0
        self._pause_requested = False
        self._answer: str | None = None
        self._seated = False
        self._specimen_id = ""
        self._notes: list[str] = []
        if auto_release and rig.person is not None:
            rig.person.press_release = self.request_release

    def live_dropped(self) -> dict[str, int]:
        """Drops of the trial now recording, per topic (empty between trials)."""
        recorder = self._recorder
        return recorder.dropped if recorder is not None else {}

    # --- the run ---------------------------------------------------------------------

    def run(self) -> list[TrialResult]:
        """Run every remaining trial; the rig is left stopped and safe however this ends."""
        try:
            try:
                self._home()
                pending = list(self.trials)
                while pending:
                    if self._attempt(pending[0]) == "next":
                        pending.pop(0)
            except _Stop as stop:  # a stop between trials that nobody is asked about
                raise RunStopped(stop.reason) from None
            self.session.journal.append("session_finished", trials=len(self.results))
            self._notify(type="session_finished", results=self.results)
            return self.results
        except BaseException as e:
            problems = self.rig.safe_stop()
            reason = str(e) if isinstance(e, RigError) else describe(e)
            entry = {
                "trial": self.trial_index,
                "reason": reason,
                "safe_stop_problems": problems,
                "resume": f"rig run --resume {self.session.path}",
            }
            cause = e.__cause__ if isinstance(e, RunFault) and e.__cause__ is not None else e
            if not isinstance(cause, RigError):  # a bug, not a fault we know: keep its trace
                entry["traceback"] = "".join(traceback.format_exception(cause))
            self._journal_best_effort("session_stopped", **entry)
            stopped = isinstance(e, RunStopped)
            self._notify(type="session_stopped", reason=reason, fault=not stopped)
            if isinstance(e, Exception) and not isinstance(e, RunStopped | RunFault):
                raise RunFault(reason) from e
            raise
        finally:
            self.phase = "idle"

    def _attempt(self, index: int) -> str:
        """One attempt at trial `index`; returns `rerun` or `next` (`end` raises)."""
        try:
            self._between_trials()
            result = self._run_trial(self.schedule.trials[index - 1])
            return self._after_trial(result)
        except _Stop as stop:
            return self._after_stop(stop, index)

    def _between_trials(self) -> None:
        if self._pause_requested:
            self._set_phase("paused")
            self.session.journal.append("paused", after_trial=self.trial_index)
            self._idle_until(lambda: not self._pause_requested)
            self.session.journal.append("resumed")
        free = shutil.disk_usage(self.session.path).free
        if free < self.qa.min_free_disk_mb * 1e6:
            raise RunFault(
                f"only {free / 1e6:.0f} MB free on the disk of {self.session.path}, less than "
                f"the {self.qa.min_free_disk_mb:g} MB a trial needs ([qa] min_free_disk_mb): "
                "free some space, then resume the session"
            )

    def _after_trial(self, result: TrialResult) -> str:
        if result.qa != "fail":
            return "next"
        self.session.journal.append(
            "rerun_offered", trial=result.index, file=result.file, reason=result.qa_reason
        )
        if not self.interactive:
            self._notify(
                type="notice",
                level="warning",
                text=f"trial {result.index} failed QA ({result.qa_reason}); `rig run --resume "
                f"{self.session.path}` re-runs it",
            )
            return "next"
        choice = self._ask("qa_review", result.index, f"QA failed: {result.qa_reason}")
        if choice == "end":
            raise RunStopped(f"the operator ended the session after trial {result.index}")
        return choice

    def _after_stop(self, stop: _Stop, index: int) -> str:
        while True:
            if not (stop.ask and self.interactive):
                raise RunStopped(stop.reason)
            try:
                choice = self._ask("stopped", index, stop.reason)
                if choice == "end":
                    raise RunStopped(f"{stop.reason}; the operator ended the session")
                if self.rig.person is not None:
                    self.rig.person.unseat()
                self._home()  # from wherever the stop left the arm
                return choice
            except _Stop as again:
                stop = again

    def _ask(self, kind: str, index: int, reason: str) -> str:
        self._answer = None
        self._set_phase(kind)
        self._notify(type="question", kind=kind, trial=index, reason=reason, choices=CHOICES)
        self._idle_until(lambda: self._answer is not None)
        choice = self._answer
        self.session.journal.append(
            "operator_decision", trial=index, question=kind, reason=reason, choice=choice
        )
        return choice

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

    def _seat(self, trial: ScheduledTrial) -> None:
        self._set_phase("seating")
        if self.confirm_seating:
            self._seated = False
            self._notify(
                type="prompt", kind="seat", trial=trial.index, specimen_id=self._specimen_id
            )
            self._idle_until(lambda: self._seated)
            self.session.journal.append("seated", trial=trial.index, specimen_id=self._specimen_id)
        if self.rig.person is not None:
            self.rig.person.seat(trial.index, self.spec.string_on_magnet)

    def _run_trial(self, trial: ScheduledTrial) -> TrialResult:
        rig, timing, journal = self.rig, self.rig.config.trial, self.session.journal
        self.trial_index = trial.index
        self._release_ns, self._notes = None, []
        previous = self.session.latest_attempt(trial.index)
        path = self.session.next_trial_path(trial.index)
        attempt = parse_trial_name(path.name)[1]
        supersedes = previous.path.name if previous else ""
        self._seat(trial)
        rig.magnet.engage()
        rec = TrialRecording(
            rig,
            path,
            trial_metadata(
                trial,
                attempt,
                supersedes,
                self.spec.name,
                self.session,
                self.schedule.seed,
                self._specimen_id,
            ),
            self.session.record.get("rig_text", ""),
            block=self._virtual,
        )
        self._recorder, self._sink = rec.recorder, rec.sink
        journal.append(
            "trial_started",
            trial=trial.index,
            attempt=attempt,
            file=rec.recorder.partial_path.name,
            supersedes=supersedes,
            specimen_id=self._specimen_id,
            session_time_ns=rig.clock.now_ns(),
        )
        self._notify(
            type="trial_started",
            trial=trial.index,
            attempt=attempt,
            total=len(self.schedule.trials),
            file=path.name,
            pull=trial.pull.as_dict(),
            duration_s=trial.pull_trajectory.duration_s,
            specimen_id=self._specimen_id,
        )
        rec.subscribe()
        self._health.watch(rec.tally, rec.sink, rec.start_ns)
        status, reason, stop, fault = "complete", "", None, None
        try:
            self._event("recording_started", trial=trial.index, attempt=attempt)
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
        except _Stop as e:  # the stop command already stopped the arm and made outputs safe
            status, reason, stop = "aborted", e.reason, e
        except Exception as e:  # a device, the recording or a watchdog failed
            rig.safe_stop()
            status, reason, fault = "aborted", describe(e), e
        finally:
            self._health.unwatch()
            rec.unsubscribe()
        if status == "aborted":
            self._event("trial_aborted", reason=reason, fault=fault is not None)
        self._recorder = self._sink = None
        result, error = rec.finish(
            trial.index,
            attempt,
            status,
            reason,
            self.qa,
            self._release_ns,
            self._notes,
            self._specimen_id,
        )
        if error is not None and fault is None:
            rig.safe_stop()
            fault = error
        self.results.append(result)
        entry = rec.journal_entry(result, supersedes)
        if fault is not None:
            self._journal_best_effort("trial_aborted", fault=True, **entry)
        else:
            kind = "trial_finished" if result.status == "complete" else "trial_aborted"
            journal.append(kind, **entry)
        self._notify(type="trial_finished", trial=trial.index, result=result)
        if fault is not None:
            raise RunFault(f"trial {trial.index}: {result.reason}") from fault
        if stop is not None:
            raise stop
        self._set_phase("returning")
        rig.valve.release()
        self._wait(timing.open_s)
        self._move(trial.return_trajectory)
        if rig.person is not None:
            rig.person.unseat()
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
                command = self._commands.get_nowait()
            except queue.Empty:
                break
            self._serve(*command)
        self._health(clock.now_ns())

    def _idle_until(self, done) -> None:
        """Serve commands until `done()`; on unpaced virtual time the world holds still."""
        while not done():
            if not self._virtual:
                self._tick()
                continue
            try:
                command = self._commands.get(timeout=IDLE_POLL_S)
            except queue.Empty:
                continue
            self._serve(*command)

    def _serve(self, command: str, *args) -> None:
        if command == "stop":
            reason, ask = args
            self.rig.arm.stop()
            self.rig.safe_stop()
            raise _Stop(reason, ask)
        if command == "release":
            self._release(*args)
        elif command == "pause":
            self._pause_requested = True
            self._notify(type="notice", text="pausing after this trial; p again to go on")
        elif command == "resume":
            self._pause_requested = False
        elif command == "mark":
            self._mark(*args)
        elif command == "specimen":
            self._specimen_id = str(args[0]).strip()
            self.session.journal.append(
                "specimen_declared", specimen_id=self._specimen_id, after_trial=self.trial_index
            )
            self._notify(type="notice", text=f"tomato {self._specimen_id!r} from the next trial on")
        elif command == "seated":
            self._seated = True
        elif command == "answer" and args[0] in CHOICES:
            self._answer = args[0]

    def _release(self, source: str, requested_ns: int) -> None:
        refused = None
        if not self.spec.release_allowed:
            refused = (
                f"the {self.spec.name} protocol has no release: its string is on a fixed point"
            )
        elif self.phase != "pulling":
            refused = f"release works only while the arm pulls, not while {self.phase}"
        elif self._release_ns is not None:
            refused = "the release has already fired in this trial"
        if refused is not None:
            self._event("release_refused", source=source, reason=refused)
            if self._sink is None:  # no trial file to hold it: the journal keeps the press
                self.session.journal.append(
                    "release_refused", trial=self.trial_index, source=source, reason=refused
                )
            return
        self.rig.magnet.release()
        self._release_ns = self.rig.clock.now_ns()
        latency_ms = round((time.monotonic_ns() - requested_ns) / 1e6, 3)
        # the latency is wall time: journal only, so the recorded bytes stay reproducible
        self._event("release_fired", source=source, notify={"latency_ms": latency_ms})
        self.session.journal.append(
            "release_fired",
            trial=self.trial_index,
            source=source,
            session_time_ns=self._release_ns,
            latency_ms=latency_ms,
        )

    def _mark(self, note: str, source: str) -> None:
        note = " ".join(str(note).split())[:200]
        if not note:
            return
        recording = self._sink is not None
        if recording:
            self._notes.append(note)
        self._event("mark", source=source, note=note)
        self.session.journal.append(
            "mark",
            trial=self.trial_index,
            note=note,
            on_events=recording,
            session_time_ns=self.rig.clock.now_ns(),
        )

    # --- reporting -------------------------------------------------------------------

    def _event(self, kind: str, notify: dict | None = None, **detail) -> None:
        t = self.rig.clock.now_ns()
        source = str(detail.pop("source", "runner"))
        if self._sink is not None:
            self._sink(Sample("/events", t, t, Event(kind=kind, detail=detail, source=source)))
        self._notify(
            type="event",
            kind=kind,
            source=source,
            detail=detail,
            trial=self.trial_index,
            recorded=self._sink is not None,
            **(notify or {}),
        )

    def _set_phase(self, phase: str) -> None:
        self.phase = phase
        if self._recorder is not None:
            self._recorder.flush()
        self._notify(type="phase", trial=self.trial_index, phase=phase)

    def _notify(self, **update) -> None:
        for observer in self.observers:
            observer(update)

    def _journal_best_effort(self, kind: str, **fields) -> None:
        """Journal on the way out of a fault: a full disk must not hide the first error."""
        try:
            self.session.journal.append(kind, **fields)
        except OSError as e:
            self._notify(type="notice", level="error", text=f"could not write the journal: {e}")
