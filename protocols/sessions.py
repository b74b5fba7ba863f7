"""The session API: start, resume and recover a session from Python.

The `rig run` command, the tests, the benchmarks and a notebook all go through here:

    from protocols import start_session, resume_session

    results = start_session("slip", 5, seed=7).run()        # the built-in simulated rig
    with resume_session("sessions/20261215T101500Z_slip") as run:
        run.run()

`start_session` draws the schedule from the seed, builds the (unconnected) rig and
makes a new session folder; `SessionRun.run()` connects, runs every trial on the
calling thread and closes the rig into its safe states however it ends.
"""

import os
import secrets
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

from acquisition import Session, SessionRecord, create_session, open_session
from acquisition.integrity import last_recorded_ns
from acquisition.provenance import git_commit, versions
from acquisition.record import ProtocolOrigin
from acquisition.recovery import RecoveredTrial, recover_trials
from protocols.live import GraspClassifier, LiveGraspState
from protocols.live_view import LiveView, live_port
from protocols.operator import Operator, PersonAtConsole, SimulatedOperator, Unattended
from protocols.registry import RegisteredProtocol, get_protocol
from protocols.results import TrialResult
from protocols.resume import ResumePlan, plan_resume
from protocols.runner import Observer, TrialRunner
from protocols.schedule import Schedule, build_schedule, seed_streams
from rig.assembly import Rig
from rig.config import RigConfig, RigFile, read_rig
from rig.errors import ConfigError, RecordingError
from rig.factory import build_rig, draw_specimens
from rig.folders import read_only
from rig.interfaces import SimulatedPerson, Stream
from rig.logs import log_file

__all__ = [
    "NeedsPersonError",
    "RecoveredTrial",
    "SessionRun",
    "WireSimulators",
    "new_seed",
    "plan_session",
    "protocol_rig",
    "recorded_rig",
    "recover_session",
    "resume_session",
    "session_specimens",
    "start_session",
]

SEED_RANGE = 2**31


class WireSimulators(Protocol):
    """Running wire-level simulators (`rig.factory.wire_simulators`), as a session uses them."""

    specimens: list[Any]
    operator: SimulatedPerson

    def rig_config(self) -> RigConfig: ...

    def truth_stream(self, clock: Any) -> Stream: ...


class NeedsPersonError(ConfigError):
    """A protocol that needs a person was asked to run on the real rig without one."""


@dataclass
class SessionRun:
    """A session folder, a built (unconnected) rig and a runner ready to go.

    `resumed` is what a resume found (None for a new session); `close_problems` what
    closing the rig reported, after `run()` or `connected()`; `live` the live view's
    server (its `url`) when one was asked for, open until `close()`.
    """

    rig: Rig
    runner: TrialRunner
    session: Session
    schedule: Schedule
    resumed: ResumePlan | None = None
    close_problems: list[str] = field(default_factory=list)
    live: LiveView | None = None
    _exit: ExitStack = field(default_factory=ExitStack, repr=False)

    @property
    def remaining(self) -> list[int]:
        """The trials this run will record, in order."""
        return list(self.runner.trials)

    def run(self, observers: tuple[Observer, ...] = ()) -> list[TrialResult]:
        """Connect, run every remaining trial on this thread, close the rig safely.

        Raises `RunStopped` (a stop request) or `RunFault` (a device, the recording or a
        watchdog failed); the rig is stopped and safe either way.
        """
        self.runner.observers.extend(observers)
        try:
            with self.connected():
                return self.runner.run()
        finally:
            self.close()

    @contextmanager
    def connected(self):
        """Connect the rig for the block; close it into its safe states however it ends.

        What the drivers log meanwhile (the xArm SDK's chatter included) goes to the
        session's `session.log`.
        """
        with log_file(self.session.path):
            self.rig.connect()
            try:
                if self.live is not None:
                    self.live.attach(self.runner)
                yield self
            finally:
                if self.live is not None:
                    self.live.detach()
                self.close_problems = self.rig.close()

    def close(self) -> None:
        """Let go of the session (another `rig run --resume` may take it)."""
        self._exit.close()

    def __enter__(self) -> "SessionRun":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def plan_session(
    protocol: str,
    n: int,
    rig: RigConfig | RigFile | str | Path | None = None,
    seed: int | None = None,
    simulate: bool = False,
) -> Schedule:
    """Draw and check a session's schedule without building anything (a dry run)."""
    spec = get_protocol(protocol)
    config = protocol_rig(_rig_file(rig, simulate), spec.spec).config
    seed = _seed(seed)
    records = _specimen_records(config, seed, n)
    return build_schedule(config, spec.name, _count(n), seed, records, spec.spec)


def start_session(
    protocol: str,
    n: int,
    *,
    rig: RigConfig | RigFile | str | Path | None = None,
    simulate: bool = False,
    seed: int | None = None,
    out: str | Path = "sessions",
    realtime: bool | None = None,
    console: bool = False,
    wire: WireSimulators | None = None,
    live: bool | int | None = None,
    classifier: GraspClassifier | None = None,
) -> SessionRun:
    """Draw the schedule, build the rig and open a new session under `out`: all but running.

    Args:
        protocol: an installed protocol's name (`rig protocols` lists them).
        n: trials to record.
        rig: a rig file's path, a `RigFile` or `RigConfig`; None: the built-in simulated rig.
        simulate: simulate every device of that rig (its motion, limits and timing stay).
        seed: the session seed (drawn, and recorded, when None).
        out: the folder that holds session folders; a new one is made in it.
        realtime: pace a simulated rig to the wall clock (None: when a person is at the
            console, so that they can press release in time).
        console: a person at the operator console fires the release and answers
            questions (on a simulated rig its simulated person still seats the
            tomatoes); otherwise the simulated operator does everything, and a protocol
            that needs a person refuses the real rig.
        wire: running wire-level simulators to record against (every real driver).
        live: serve the streams and events to Foxglove while it runs, on 127.0.0.1 at
            this port (True: 8765; 0: any free port); `SessionRun.live.url` says where.
            A simulated rig is then paced to the wall clock unless `realtime` says not.
        classifier: an online grasp-state classifier (`analysis.online.load_online`, or
            any `protocols.live.GraspClassifier`): it decides on every /board sample while
            a trial records, off the runner's thread, and its decisions go on
            `/grasp_state`, to the console and to the plan (`TrialContext.grasp_state`).
    """
    n, seed = _count(n), _seed(seed)
    port = live_port(live)
    registered = get_protocol(protocol)
    rig_file = protocol_rig(_rig_file(rig, simulate), registered.spec)
    config, hardware, person = rig_file.config, None, None
    specimens = session_specimens(config, seed, n)
    if wire is not None:
        config, person, specimens = wire.rig_config(), wire.operator, wire.specimens
        hardware = "wire-level simulators (fake xArm, pty board)"
    schedule = build_schedule(
        config, registered.name, n, seed, _records(specimens), registered.spec
    )
    realtime = _paced(realtime, console or port is not None, config)
    built = _with_truth(build_rig(config, seed, specimens, realtime=realtime, person=person), wire)
    operator = _operator(registered, built, console)
    record = SessionRecord(
        protocol=registered.name,
        protocol_origin=_origin(registered),
        seed=seed,
        n=n,
        rig_source=rig_file.source,
        rig_text=rig_file.text,
        rig=config.model_dump(mode="json"),
        simulated=config.is_simulated,
        realtime=realtime,
        schedule=schedule.as_record(),
        versions=versions(),
        git_commit=git_commit(),
        hardware=hardware or ("simulated rig (SimWorld)" if config.is_simulated else "lab rig"),
    )
    if classifier is not None:
        record = record.model_copy(update={"classifier": classifier.name})
    exit_stack = ExitStack()
    stream = _grasp_state(classifier, exit_stack)
    # first: a port in use leaves no session behind
    view = _live(port, built, exit_stack, stream)
    try:
        session = create_session(Path(out), record)
        exit_stack.enter_context(session.locked())  # a `--resume` of it waits for this run
    except BaseException:
        exit_stack.close()
        raise
    runner = TrialRunner(built, registered, schedule, session, operator, live=stream)
    return SessionRun(built, runner, session, schedule, live=view, _exit=exit_stack)


def resume_session(
    path: str | Path,
    *,
    realtime: bool | None = None,
    console: bool = False,
    wire: WireSimulators | None = None,
    live: bool | int | None = None,
    classifier: GraspClassifier | None = None,
) -> SessionRun:
    """Rebuild a session's rig and schedule from its session.json and go on where it stopped.

    Takes the session (one `rig run` at a time), recovers what a crash left (journalled,
    nothing overwritten) and plans every trial without a good file yet; `run()` records
    them. `remaining` is empty when every trial stands. `wire`: running wire-level
    simulators for a session recorded against them (their addresses replace the recorded
    ones). `live`: a live view, as for `start_session`.
    """
    port = live_port(live)
    exit_stack = ExitStack()
    session = exit_stack.enter_context(open_session(Path(path)).locked())
    try:
        problem = read_only(session.path)
        if problem:
            raise ConfigError(
                f"{session.path} cannot be resumed: {problem}; a resume writes new trial "
                "files and journal lines into the session folder"
            )
        record = session.record
        registered = get_protocol(record.protocol)
        config, person = recorded_rig(session), None
        specimens = session_specimens(config, record.seed, record.n)
        if wire is not None:
            config, person, specimens = wire.rig_config(), wire.operator, wire.specimens
        schedule = build_schedule(
            config, registered.name, record.n, record.seed, _records(specimens), registered.spec
        )
        if schedule.as_record() != record.schedule:
            raise ConfigError(
                f"the schedule of {session.path} plans differently here than when it was "
                "recorded (different planner or versions, see session.json); resume it with "
                "the versions it was recorded with"
            )
        realtime = _paced(realtime, console or port is not None, config)
        start_ns = resumed_clock_ns(session)
        built = _with_truth(
            build_rig(
                config,
                record.seed,
                specimens,
                realtime=realtime,
                person=person,
                clock_start_ns=start_ns,
            ),
            wire,
        )
        operator = _operator(registered, built, console)
        plan = plan_resume(session, record.n, config.qa.min_free_disk_mb)
        plan.problems.extend(_version_notes(record, registered))
        if plan.trials:
            try:
                session.journal.append(
                    "session_resumed",
                    trials=plan.trials,
                    standing=plan.good,
                    recovered=plan.recovered,
                    clock_start_ns=start_ns,
                    pid=os.getpid(),
                    versions=versions(),
                    git_commit=git_commit(),
                )
            except OSError as e:
                raise RecordingError(
                    f"cannot write the journal of {session.path} ({e.strerror or e}): "
                    "free some space or fix its permissions, then resume the session"
                ) from None
        stream = _grasp_state(classifier, exit_stack)
        runner = TrialRunner(
            built, registered, schedule, session, operator, trials=plan.trials, live=stream
        )
        view = _live(port, built, exit_stack, stream)
    except BaseException:
        exit_stack.close()
        raise
    return SessionRun(built, runner, session, schedule, resumed=plan, live=view, _exit=exit_stack)


def recover_session(path: str | Path) -> list[RecoveredTrial]:
    """Rebuild a readable file from every trial a crash left as `.partial` (kept as it was)."""
    with open_session(Path(path)).locked() as session:
        return recover_trials(session)


RESUME_GAP_NS = 1_000_000_000


def resumed_clock_ns(session: Session) -> int:
    """Where a resumed session's clock starts: a whole second at least 1 s after its last
    recorded message, so that its new trials never overlap the old ones on the session
    clock. A session with nothing recorded starts at 0, as a new one does.
    """
    last = last_recorded_ns(session)
    if last <= 0:
        return 0
    return -(-(last + RESUME_GAP_NS) // RESUME_GAP_NS) * RESUME_GAP_NS


def recorded_rig(session: Session) -> RigConfig:
    """The rig a session was recorded with, as its session.json holds it."""
    try:
        return RigConfig.model_validate(session.record.rig)
    except ValueError as e:
        raise ConfigError(
            f"{session.path}/session.json holds a rig this suite cannot read ({e}); resume "
            "it with the version it was recorded with"
        ) from None


def session_specimens(config: RigConfig, seed: int, n: int) -> list[Any] | None:
    """The simulated specimens of a session's trials (None on a real rig)."""
    if not config.is_simulated:
        return None
    return draw_specimens(config, seed_streams(seed)[1], n)


# --- helpers ---------------------------------------------------------------------------


def protocol_rig(rig_file: RigFile, spec) -> RigFile:
    """The rig file as a protocol runs it: a `plant` protocol on a simulated rig runs on
    the plant world (`[sim] mount = "plant"`), whatever the file's own mount."""
    config = rig_file.config
    if spec.mount != "plant" or config.sim.mount == "plant":
        return rig_file
    sim = config.sim.model_copy(update={"mount": "plant"})
    return replace(rig_file, config=config.model_copy(update={"sim": sim}))


def _with_truth(rig: Rig, wire: WireSimulators | None) -> Rig:
    """A rig of real drivers on wire-level simulators records their world's truth too."""
    if wire is None:
        return rig
    return replace(rig, extra_streams=(*rig.extra_streams, wire.truth_stream(rig.clock)))


def _rig_file(rig: RigConfig | RigFile | str | Path | None, simulate: bool) -> RigFile:
    if isinstance(rig, RigConfig):
        rig = RigFile(rig, rig.name, "")
    elif not isinstance(rig, RigFile):
        rig = read_rig(rig)
    return rig.simulated() if simulate else rig


def _grasp_state(classifier: GraspClassifier | None, exit_stack: ExitStack):
    """The runner's live grasp state around `classifier`, closed with the session."""
    if classifier is None:
        return None
    stream = LiveGraspState(classifier)
    exit_stack.callback(stream.close)
    return stream


def _live(port: int | None, rig: Rig, exit_stack: ExitStack, stream=None) -> LiveView | None:
    """The session's live view, started, closed with the session; None when not asked."""
    if port is None:
        return None
    extra = (stream.channel(),) if stream is not None else ()
    view = LiveView(rig, port, extra).start()
    exit_stack.callback(view.close)
    return view


def _paced(realtime: bool | None, watched: bool, config: RigConfig) -> bool:
    """Pace a simulated rig when someone watches it (the console, a live view), unless told."""
    if realtime is None:
        return watched and config.is_simulated
    return realtime


def _operator(registered: RegisteredProtocol, rig: Rig, console: bool) -> Operator:
    spec = registered.spec
    if console:
        return PersonAtConsole(stand_in=rig.person)
    if rig.person is not None:
        return SimulatedOperator(rig.person)
    if not spec.needs_person:
        return Unattended()
    raise NeedsPersonError(
        f"the {spec.name} protocol needs a person at the real rig "
        f"({' and '.join(spec.operator_steps)} each trial): run it with a person at the "
        "operator console, or on the simulated rig"
    )


def _origin(registered: RegisteredProtocol) -> ProtocolOrigin:
    return ProtocolOrigin(
        distribution=registered.distribution,
        version=registered.version,
        entry_point=registered.entry_point,
    )


def _version_notes(record: SessionRecord, registered: RegisteredProtocol) -> list[str]:
    then = record.protocol_origin
    if then is None or then == _origin(registered):
        return []
    return [
        f"the {record.protocol} protocol was {then.distribution} {then.version} when the "
        f"session was recorded and is {registered.distribution} {registered.version} now"
    ]


def _records(specimens: list[Any] | None) -> list[dict] | None:
    return [s.as_dict() for s in specimens] if specimens else None


def _specimen_records(config: RigConfig, seed: int, n: int) -> list[dict] | None:
    return _records(session_specimens(config, seed, n))


def new_seed() -> int:
    """A fresh session seed (recorded in session.json, so the session can be run again)."""
    return secrets.randbelow(SEED_RANGE)


def _seed(seed: int | None) -> int:
    if seed is None:
        return new_seed()
    if not 0 <= seed < 2**63:
        raise ConfigError(f"a session seed is a whole number from 0 to 2**63 - 1, not {seed}")
    return seed


def _count(n: int) -> int:
    if n < 1:
        raise ConfigError(f"a session needs at least 1 trial, not {n}")
    return n
