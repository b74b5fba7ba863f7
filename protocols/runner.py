"""The trial runner: the engine that executes a protocol's plan, trial after trial.

It runs in a worker thread and is the same for every rig and every protocol. The plan
says what a trial does (`protocols.context`); the runner keeps what every trial needs:

- the 10 ms tick: it serves the requests other threads queued (`protocols.requests`:
  release, stop, pause, marks, the operator's answers) and checks every device, the
  stream watchdog and the recording (`protocols.health`);
- the recording's lifecycle (one MCAP file per attempt, finished however it ends) and
  the journal;
- the session around the trials: homing, pausing, the disk check, the quality gate, the
  questions after a stop, and the safe stop on every way out.

It tells observers what happens with `protocols.updates`; observers run on the runner's
thread and must return at once. A new step for plans goes into `TrialContext` and, if it
needs the rig, a method here; a new request is a dataclass in `protocols.requests` and a
case in `_serve`.
"""

import queue
import shutil
import time
import traceback
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import replace

from acquisition import Session
from protocols import interpreter
from protocols.context import StopRequested, TrialContext
from protocols.health import HealthCheck
from protocols.latest import LatestSamples
from protocols.live import Decision, LiveGraspState
from protocols.operator import Operator
from protocols.recording import TrialRecording, trial_metadata
from protocols.registry import RegisteredProtocol
from protocols.requests import (
    Answer,
    Choice,
    ConfirmSeated,
    DeclareSpecimen,
    Mark,
    Pause,
    Release,
    Request,
    Resume,
    RunnerRequests,
    Stop,
)
from protocols.results import RunFault, RunStopped, TrialResult, describe
from protocols.schedule import Schedule, ScheduledTrial
from protocols.spec import Mount
from protocols.updates import (
    EventHappened,
    GraspStateChanged,
    Level,
    Notice,
    PhaseChanged,
    Prompt,
    Question,
    SessionFinished,
    SessionStopped,
    TrialFinished,
    TrialStarted,
    Update,
)
from rig.assembly import Rig
from rig.errors import ConfigError, LimitError, RigError
from rig.safety import motion_check
from rig.samples import Event, Sample
from trajectories import Pose, Trajectory, plan_line, pull_target

TICK_NS = 10_000_000
IDLE_POLL_S = 0.05  # how often a runner on unpaced virtual time looks for a person's answer
AT_POSE_MM = 0.5  # the arm is where a motion left it if it is this close

Observer = Callable[[Update], None]

__all__ = ["RunFault", "RunStopped", "TrialResult", "TrialRunner"]


class TrialRunner(RunnerRequests):
    """Runs a schedule's trials on a connected rig with one protocol, one file per attempt.

    `trials` are the indices still to run (all of them by default). The `operator`
    seats each tomato; if it answers questions, a stop or a failed quality gate asks
    it whether to re-run, go on or end, otherwise a stop ends the run and a failed gate
    is journalled for `--resume`.
    """

    def __init__(
        self,
        rig: Rig,
        protocol: RegisteredProtocol,
        schedule: Schedule,
        session: Session,
        operator: Operator,
        observers: Iterable[Observer] = (),
        trials: list[int] | None = None,
        live: LiveGraspState | None = None,
    ) -> None:
        super().__init__()
        self.rig = rig
        self.protocol = protocol
        self.spec = protocol.spec
        self.schedule = schedule
        self.session = session
        self.operator = operator
        self.observers: list[Observer] = list(observers)
        self.trials = list(trials) if trials is not None else [t.index for t in schedule.trials]
        self.results: list[TrialResult] = []
        self.phase = "idle"
        self.trial_index = 0
        self.qa = rig.config.qa
        self._health = HealthCheck(rig, self.qa.stall_timeout_s)
        # unpaced virtual time: waiting for a person must not spin the simulated world
        self._virtual = not rig.clock.runs_by_itself
        self._recording: TrialRecording | None = None
        self._latest = LatestSamples()
        self._release_ns: int | None = None
        self._pause_requested = False
        self._answer: Choice | None = None
        self._seated = False
        self._specimen_id = ""
        self._notes: list[str] = []
        self._event_subscribers: tuple[Callable[[Sample], None], ...] = ()
        self._recorded_subscribers: tuple[Callable[[Sample], None], ...] = ()
        # the online classifier (`rig run --classifier`), None without one
        self.live = live
        self._decision_seen = 0
        self._shown_state = ""
        operator.attach(self)

    @property
    def interactive(self) -> bool:
        """Whether someone answers the runner's questions (the console's person)."""
        return self.operator.answers_questions

    @property
    def recording_now(self) -> bool:
        return self._recording is not None

    def subscribe_events(self, callback: Callable[[Sample], None]) -> Callable[[], None]:
        """Call `callback(sample)` with every /events sample, recording or not (the live view).

        It runs on the runner's thread and must return at once. Returns the unsubscribe.
        """
        self._event_subscribers = (*self._event_subscribers, callback)

        def unsubscribe() -> None:
            self._event_subscribers = tuple(c for c in self._event_subscribers if c is not callback)

        return unsubscribe

    def subscribe_recorded(self, callback: Callable[[Sample], None]) -> Callable[[], None]:
        """Call `callback(sample)` with every stream sample a trial records, while it records.

        Subscribed to the streams exactly when the recorder is, so a simulated rig does the
        same work (and draws the same numbers) as without it. It runs on the devices'
        threads and must return at once. Returns the unsubscribe.
        """
        self._recorded_subscribers = (*self._recorded_subscribers, callback)

        def unsubscribe() -> None:
            self._recorded_subscribers = tuple(
                c for c in self._recorded_subscribers if c is not callback
            )

        return unsubscribe

    def live_dropped(self) -> dict[str, int]:
        """Drops of the trial now recording, per topic (empty between trials)."""
        recording = self._recording
        return recording.recorder.dropped if recording is not None else {}

    # --- the run ---------------------------------------------------------------------

    def run(self) -> list[TrialResult]:
        """Run every remaining trial; the rig is left stopped and safe however this ends."""
        acts_on_decisions = self.live is not None and not self.rig.config.is_simulated
        with interpreter.tuned_for_control(acts_on_decisions):
            return self._run()

    def _run(self) -> list[TrialResult]:
        try:
            try:
                self.go_home(announce=True)
                pending = list(self.trials)
                while pending:
                    if self._attempt(pending[0]) == "next":
                        pending.pop(0)
            except StopRequested as stop:  # a stop between trials that nobody is asked about
                raise RunStopped(stop.reason) from None
            self.session.journal.append("session_finished", trials=len(self.results))
            self._notify(SessionFinished(self.results))
            return self.results
        except BaseException as e:
            self._stopped(e)
            if isinstance(e, Exception) and not isinstance(e, RunStopped | RunFault):
                raise RunFault(describe(e)) from e
            raise
        finally:
            self.phase = "idle"

    def _stopped(self, e: BaseException) -> None:
        """Stop safely and journal why the run ended early."""
        problems = self.rig.safe_stop()
        reason = str(e) if isinstance(e, RigError) else describe(e)
        entry: dict[str, object] = {
            "trial": self.trial_index,
            "reason": reason,
            "safe_stop_problems": problems,
            "resume": f"rig run --resume {self.session.path}",
        }
        cause = e.__cause__ if isinstance(e, RunFault) and e.__cause__ is not None else e
        if not isinstance(cause, RigError):  # a bug, not a fault we know: keep its trace
            entry["traceback"] = "".join(traceback.format_exception(cause))
        self._journal_best_effort("session_stopped", **entry)
        self._notify(SessionStopped(reason, fault=not isinstance(e, RunStopped)))

    def _attempt(self, index: int) -> str:
        """One attempt at trial `index`; returns `rerun` or `next` (`end` raises)."""
        try:
            self._between_trials()
            context = self._new_context(self.schedule.trials[index - 1])
            self.spec.plan(context)
            if context.result is None:
                raise RunFault(
                    f"the {self.spec.name} protocol's plan ended trial {index} without "
                    "recording it: a plan records its trial in `with trial.recording():`"
                )
            self.wait_while_moving()
            self.operator.unseat()
            return self._after_trial(context.result)
        except StopRequested as stop:
            return self._after_stop(stop, index)

    def _new_context(self, trial: ScheduledTrial) -> TrialContext:
        self.trial_index = trial.index
        self._release_ns, self._notes = None, []
        self.go_home()  # a plan that did not return home left the arm elsewhere
        return TrialContext(self, trial, self.session.next_attempt(trial.index))

    def _between_trials(self) -> None:
        if self._pause_requested:
            self.set_phase("paused")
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
            self._say(
                f"trial {result.index} failed QA ({result.qa_reason}); `rig run --resume "
                f"{self.session.path}` re-runs it",
                "warning",
            )
            return "next"
        choice = self._ask("qa_review", result.index, f"QA failed: {result.qa_reason}")
        if choice == "end":
            raise RunStopped(f"the operator ended the session after trial {result.index}")
        return choice

    def _after_stop(self, stop: StopRequested, index: int) -> str:
        while True:
            if not (stop.ask and self.interactive):
                raise RunStopped(stop.reason)
            try:
                choice = self._ask("stopped", index, stop.reason)
                if choice == "end":
                    raise RunStopped(f"{stop.reason}; the operator ended the session")
                self.operator.unseat()
                self.go_home(announce=True)  # from wherever the stop left the arm
                return choice
            except StopRequested as again:
                stop = again

    def _ask(self, kind, index: int, reason: str) -> Choice:
        self._answer = None
        self.set_phase(kind)
        self._notify(Question(kind, index, reason))
        self._idle_until(lambda: self._answer is not None)
        choice: Choice = self._answer or "end"  # set: _idle_until returned because of it
        self.session.journal.append(
            "operator_decision", trial=index, question=kind, reason=reason, choice=choice
        )
        return choice

    # --- what the trial context asks for ---------------------------------------------

    def go_home(self, planned: Trajectory | None = None, announce: bool = False) -> None:
        """Move home: along `planned` if the arm is at its start, else a checked line."""
        home = self.rig.config.motion.home.to_pose()
        pose = self.rig.arm.pose()
        if announce:
            self.set_phase("homing")
        if planned is not None and _distance_mm(pose, planned.start) <= AT_POSE_MM:
            self._move(planned)
        elif _distance_mm(pose, home) > AT_POSE_MM:
            if not announce:
                self.set_phase("homing")
            cfg = self.rig.config.motion
            self._move(plan_line(pose, home, cfg.return_speed_mm_s, cfg.return_acceleration_mm_s2))

    def seat(self, trial: ScheduledTrial) -> None:
        """The operator seats the tomato; the magnet holds whatever hangs from it."""
        self.set_phase("seating")
        mount = self.mount_of(trial)
        self.operator.seat(trial.index, mount, lambda: self._confirm_seated(trial, mount=mount))
        if mount != "plant":  # a fruit on a plant hangs from no string
            self.rig.magnet.engage()

    def mount_of(self, trial: ScheduledTrial) -> Mount:
        """Where trial `trial`'s string is tied: drawn for it (`mixed`), or the protocol's."""
        return trial.mount or ("fixed_point" if self.spec.mount == "mixed" else self.spec.mount)

    def teach(self, trial: ScheduledTrial) -> ScheduledTrial:
        """The operator brings the gripper to a fruit on the plant and confirms (the arm in
        free-drive meanwhile); returns the trial with its drawn pull planned from that pose.

        The pull and the line home from its end are checked against the workspace box and
        speed caps before anything moves; a pose that fails is taught again where someone
        answers, else it raises (LimitError). No string, no magnet.
        """
        cfg = self.rig.config
        check = motion_check(cfg.workspace.to_workspace())
        home, arm = cfg.motion.home.to_pose(), self.rig.arm
        while True:
            self.set_phase("teaching")
            arm.free_drive(True)
            try:
                self.operator.seat(
                    trial.index, "plant", lambda: self._confirm_seated(trial, "teach")
                )
            finally:
                arm.free_drive(False)
            pose = arm.pose()
            target = pull_target(pose, trial.pull)
            pull = plan_line(pose, target, trial.pull.speed_mm_s, trial.pull.acceleration_mm_s2)
            back = plan_line(
                target, home, cfg.motion.return_speed_mm_s, cfg.motion.return_acceleration_mm_s2
            )
            try:
                check(pull)
                check(back)
            except LimitError as e:
                where = ", ".join(f"{v:.1f}" for v in pose.as_list()[:3])
                problem = f"the pull from the pose taught for trial {trial.index} ({where} mm)"
                if not self.interactive:
                    raise LimitError(f"{problem}: {e}") from None
                self._say(f"{problem}: {e}; bring the gripper to a fruit again", "warning")
                continue
            self.session.journal.append(
                "taught", trial=trial.index, pose=pose.as_list(), target=target.as_list()
            )
            return replace(trial, pull_trajectory=pull, return_trajectory=back)

    def _confirm_seated(self, trial: ScheduledTrial, kind="seat", mount: str = "") -> None:
        self._seated = False
        self._notify(Prompt(kind, trial.index, self._specimen_id, mount))
        self._idle_until(lambda: self._seated)
        self.session.journal.append("seated", trial=trial.index, specimen_id=self._specimen_id)

    @contextmanager
    def record(self, context: TrialContext) -> Iterator[None]:
        """Record one attempt; finish its file and journal it however the block ends."""
        rig, trial, attempt = self.rig, context.trial, context.attempt
        previous = self.session.latest_attempt(trial.index)
        supersedes = previous.path.name if previous else ""
        path = self.session.next_trial_path(trial.index)
        metadata = trial_metadata(
            trial, attempt, supersedes, self.spec.name, self.session, self._specimen_id
        )
        live = self.live
        extra = (live.channel(),) if live is not None else ()
        rec = TrialRecording(
            rig, path, metadata, self.session.record.rig_text, self._virtual, extra
        )
        interpreter.freeze_survivors()  # no full collection stops the loop while it records
        # anything that fails before the file is finished aborts the recording (kept on disk)
        with rec:
            try:
                self._recording = rec
                self._started(context, rec, supersedes)
                status, reason, stop, fault = "complete", "", None, None
                try:
                    self.event("recording_started", {"trial": trial.index, "attempt": attempt})
                    yield
                    self.event("recording_stopped")
                except StopRequested as e:  # the request already stopped the arm, outputs safe
                    status, reason, stop = "aborted", e.reason, e
                except Exception as e:  # a device, the recording, a watchdog or the plan failed
                    rig.safe_stop()
                    status, reason, fault = "aborted", describe(e), e
                finally:
                    self._health.unwatch()
                    rec.unsubscribe()
                    self._latest.clear()
                    live_tally = live.end_trial() if live is not None else None
                    self._shown_state = ""
                if status == "aborted":
                    self.event("trial_aborted", {"reason": reason, "fault": fault is not None})
            finally:
                self._recording = None
            result, error = rec.finish(
                trial.index,
                attempt,
                status,
                reason,
                self.qa,
                self._release_ns,
                self._notes,
                self._specimen_id,
                live_tally,
            )
        context.result = result
        if error is not None and fault is None:
            rig.safe_stop()
            fault = error
        self._finished(result, rec.journal_entry(result, supersedes), fault is not None)
        if fault is not None:
            raise RunFault(f"trial {trial.index}: {result.reason}") from fault
        if stop is not None:
            raise stop

    def _started(self, context: TrialContext, rec: TrialRecording, supersedes: str) -> None:
        trial = context.trial
        self.session.journal.append(
            "trial_started",
            trial=trial.index,
            attempt=context.attempt,
            file=rec.recorder.partial_path.name,
            supersedes=supersedes,
            specimen_id=self._specimen_id,
            session_time_ns=self.rig.clock.now_ns(),
        )
        self._notify(
            TrialStarted(
                trial.index,
                context.attempt,
                len(self.schedule.trials),
                rec.recorder.path.name,
                trial.pull.as_dict(),
                trial.pull_trajectory.duration_s,
                self._specimen_id,
            )
        )
        live = self.live
        if live is None:
            rec.subscribe(self._latest, *self._recorded_subscribers)
        else:
            others = self._recorded_subscribers

            def publish(sample: Sample) -> None:  # /grasp_state: the file and the live view
                rec.sink(sample)
                for other in others:
                    other(sample)

            live.begin_trial(publish, self.rig.clock)
            self._decision_seen = live.number
            rec.subscribe(live, self._latest, *others)  # first: its arrival time
        self._health.watch(rec.tally, rec.sink, rec.start_ns)

    def _finished(self, result: TrialResult, entry: dict, fault: bool) -> None:
        self.results.append(result)
        if fault:
            self._journal_best_effort("trial_aborted", fault=True, **entry)
        else:
            kind = "trial_finished" if result.status == "complete" else "trial_aborted"
            self.session.journal.append(kind, **entry)
        self._notify(TrialFinished(result.index, result))

    def release(self, source: str, requested_ns: int | None = None) -> None:
        """Fire the release magnet, if this protocol has one and the arm is pulling."""
        refused = None
        if not self.spec.release_allowed:
            refused = (
                f"the {self.spec.name} protocol has no release: its string is on a fixed point"
            )
        elif self.trial_index and self.mount_of(self.schedule.trials[self.trial_index - 1]) != (
            "magnet"
        ):
            refused = f"trial {self.trial_index} has its string on the fixed point: no release"
        elif self.phase != "pulling":
            refused = f"release works only while the arm pulls, not while {self.phase}"
        elif self._release_ns is not None:
            refused = "the release has already fired in this trial"
        if refused is not None:
            self.event("release_refused", {"source": source, "reason": refused})
            if not self.recording_now:  # no trial file to hold it: the journal keeps the press
                self.session.journal.append(
                    "release_refused", trial=self.trial_index, source=source, reason=refused
                )
            return
        self.rig.magnet.release()
        self._release_ns = self.rig.clock.now_ns()
        requested = requested_ns if requested_ns is not None else time.monotonic_ns()
        latency_ms = round((time.monotonic_ns() - requested) / 1e6, 3)
        # the latency is wall time: journal only, so the recorded bytes stay reproducible
        self.event("release_fired", {"source": source}, latency_ms=latency_ms)
        self.session.journal.append(
            "release_fired",
            trial=self.trial_index,
            source=source,
            session_time_ns=self._release_ns,
            latency_ms=latency_ms,
        )

    def latest(self, topic: str) -> Sample | None:
        return self._latest.get(topic)

    # --- time ------------------------------------------------------------------------

    def wait(self, seconds: float) -> None:
        end = self.rig.clock.now_ns() + int(seconds * 1e9)
        while self.rig.clock.now_ns() < end:
            self._tick(end)

    def wait_until(self, condition: Callable[[], bool], timeout_s: float) -> bool:
        end = self.rig.clock.now_ns() + int(timeout_s * 1e9)
        while not condition():
            if self.rig.clock.now_ns() >= end:
                return False
            self._tick(end)
        return True

    def wait_while_moving(self, until: Callable[[], bool] | None = None) -> bool:
        while self.rig.arm.is_moving:
            if until is not None and until():
                return True
            self._tick()
        return False

    def _move(self, trajectory: Trajectory) -> None:
        self.rig.arm.move(trajectory)
        self.wait_while_moving()

    def _tick(self, until_ns: int | None = None) -> None:
        clock = self.rig.clock
        target = clock.now_ns() + TICK_NS
        target = target if until_ns is None else min(target, until_ns)
        live = self.live if self._recording is not None else None
        if live is not None and not self.rig.config.is_simulated:
            # devices that run by themselves: wake as soon as the classifier decides, so
            # that a plan acts on a decision at once, not at the next tick
            live.wait_for_decision(self._decision_seen, (target - clock.now_ns()) / 1e9)
        else:
            clock.sleep_until(target)  # an in-process simulated world advances in here
            if live is not None and self._virtual:
                live.settle()  # virtual time: the decisions up to now, as a seed gives them
        if live is not None:
            self._grasp_state(live)
        while True:
            try:
                request = self._requests.get_nowait()
            except queue.Empty:
                break
            self._serve(request)
        self._health(clock.now_ns())

    def _grasp_state(self, live: LiveGraspState) -> None:
        """Tell the observers (the console's strip) of each new decision."""
        decision = live.current()
        if decision is None or decision.number == self._decision_seen:
            return
        self._decision_seen = decision.number
        changed = decision.state != self._shown_state
        self._shown_state = decision.state
        self._notify(GraspStateChanged(self.trial_index, decision, changed))

    def grasp_state(self) -> Decision | None:
        """The newest fresh decision of the online classifier, None without a usable one.

        Fresh: about a sample at most `[correction] max_age_ms` old on the session clock.
        """
        live = self.live
        decision = live.current() if live is not None and self._recording is not None else None
        if decision is None:
            return None
        age_ms = (self.rig.clock.now_ns() - decision.sample_time_ns) / 1e6
        return decision if age_ms <= self.rig.config.correction.max_age_ms else None

    def set_grip(self, trial: ScheduledTrial) -> float | None:
        """Set the regulator to the grip drawn for `trial` (None where its protocol draws
        none: the regulator is left as it is)."""
        if trial.grip is None:
            return None
        regulator = self.rig.pressure
        if regulator is None:  # build_schedule refuses a drawn grip on such a rig
            raise ConfigError(f"trial {trial.index} has a drawn grip and the rig no regulator")
        regulator.set_fraction(trial.grip)
        self.session.journal.append("grip", trial=trial.index, fraction=trial.grip)
        return trial.grip

    def raise_grip(self, fraction: float) -> bool:
        """Set the pressure regulator, where the rig has one (False where not)."""
        regulator = self.rig.pressure
        if regulator is None:
            return False
        regulator.set_fraction(fraction)
        return True

    def corrective(self, action: str, decision: Decision, **detail: str | float | int) -> None:
        """Put a corrective action on /events with the decision and latency that caused it.

        Called right after the command left for the device: `latency_ms` is the wall time
        from the /board sample's arrival at the host to here.
        """
        latency_ms = round(decision.since_arrival_ms(), 3)
        self.event(
            "corrective_action",
            {
                "action": action,
                "state": decision.state,
                "probability": round(decision.probability, 4),
                "sample_seq": decision.sample_seq,
                "sample_time_ns": decision.sample_time_ns,
                "inference_ms": round(decision.latency_ms, 4),
                "latency_ms": latency_ms,
                **detail,
            },
            latency_ms=latency_ms,
        )

    def _idle_until(self, done: Callable[[], bool]) -> None:
        """Serve requests until `done()`; on unpaced virtual time the world holds still."""
        while not done():
            if not self._virtual:
                self._tick()
                continue
            try:
                request = self._requests.get(timeout=IDLE_POLL_S)
            except queue.Empty:
                continue
            self._serve(request)

    def _serve(self, request: Request) -> None:
        match request:
            case Stop(reason, ask):
                self.rig.arm.stop()
                self.rig.safe_stop()
                raise StopRequested(reason, ask)
            case Release(source, requested_ns):
                self.release(source, requested_ns)
            case Pause():
                self._pause_requested = True
                self._say("pausing after this trial; p again to go on")
            case Resume():
                self._pause_requested = False
            case Mark(note, source):
                self._mark(note, source)
            case DeclareSpecimen(specimen_id):
                self._specimen_id = specimen_id.strip()
                self.session.journal.append(
                    "specimen_declared",
                    specimen_id=self._specimen_id,
                    after_trial=self.trial_index,
                )
                self._say(f"tomato {self._specimen_id!r} from the next trial on")
            case ConfirmSeated():
                self._seated = True
            case Answer(choice):
                self._answer = choice

    def _mark(self, note: str, source: str) -> None:
        note = " ".join(str(note).split())[:200]
        if not note:
            return
        recording = self.recording_now
        if recording:
            self._notes.append(note)
        self.event("mark", {"source": source, "note": note})
        self.session.journal.append(
            "mark",
            trial=self.trial_index,
            note=note,
            on_events=recording,
            session_time_ns=self.rig.clock.now_ns(),
        )

    # --- reporting -------------------------------------------------------------------

    def event(
        self,
        kind: str,
        detail: dict[str, str | float | int | bool] | None = None,
        latency_ms: float | None = None,
    ) -> None:
        """Put an event on /events (while recording), hand it to the event subscribers and
        tell the observers."""
        t = self.rig.clock.now_ns()
        detail = dict(detail or {})
        source = str(detail.pop("source", "runner"))
        recording = self._recording
        subscribers = self._event_subscribers
        if recording is not None or subscribers:
            sample = Sample("/events", t, t, Event(kind=kind, detail=detail, source=source))
            if recording is not None:
                recording.sink(sample)
            for subscriber in subscribers:
                subscriber(sample)
        self._notify(
            EventHappened(self.trial_index, kind, source, detail, recording is not None, latency_ms)
        )

    def set_phase(self, phase: str) -> None:
        self.phase = phase
        if self._recording is not None:
            self._recording.recorder.flush()
        self._notify(PhaseChanged(self.trial_index, phase))

    def _say(self, text: str, level: Level = "information") -> None:
        self._notify(Notice(text, level))

    def _notify(self, update: Update) -> None:
        for observer in self.observers:
            observer(update)

    def _journal_best_effort(self, kind: str, **fields: object) -> None:
        """Journal on the way out of a fault: a full disk must not hide the first error."""
        try:
            self.session.journal.append(kind, **fields)
        except OSError as e:
            self._say(f"could not write the journal: {e}", "error")


def _distance_mm(a: Pose, b: Pose) -> float:
    return max(abs(p - q) for p, q in zip(a.as_list()[:3], b.as_list()[:3], strict=True))
