"""`rig run`: draw the schedule, open a session, run the trials, print the summary.

Also `rig run --resume SESSION`, and the choice between the operator console and the
headless progress bar. Every way out leaves the rig stopped and safe and says how to go on.
"""

import json
import os
import platform
import secrets
import signal
import subprocess
import sys
import threading
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from rich.console import Console
from rich.table import Table

from acquisition import create_session, open_session
from protocols import RunFault, RunStopped, TrialRunner, build_schedule, get_protocol, seed_streams
from protocols.progress import HeadlessProgress, summary_table
from protocols.resume import plan_resume
from rig.config import BUILTIN_SIM_RIG, RigConfig, load_rig
from rig.errors import ConfigError, RigError
from rig.factory import build_rig, wire_simulators

PACKAGES = (
    "mcap",
    "numpy",
    "opencv-python-headless",
    "pydantic",
    "toppra",
    "xarm-python-sdk",
    "foxglove-sdk",
    "rig-suite",
)


def run_command(args, console: Console) -> int:
    interactive = _console_wanted(args)
    if args.resume is not None:
        _refuse_options_with_resume(args)
        session = open_session(args.resume)
        with session.locked():
            if not args.wire_sim:
                prepared = prepare_resume(
                    session, console, realtime=args.realtime, interactive=interactive
                )
                return 0 if prepared is None else _run(prepared, console, interactive)
            config, _, n, seed = resume_record(session)
            specimens = _draw_specimens(config.simulated(), seed, n)
            with wire_simulators(config, seed, specimens) as sims:
                prepared = prepare_resume(session, console, interactive=interactive, wire=sims)
                return 0 if prepared is None else _run(prepared, console, interactive)
    if args.protocol is None or args.n is None:
        raise ConfigError(
            "--protocol and --n are needed to start a session (or --resume SESSION to continue one)"
        )
    protocol = get_protocol(args.protocol)
    if args.n < 1:
        raise ConfigError(f"--n must be at least 1, got {args.n}")
    config, source = load_rig(args.rig)
    if args.sim:
        config = config.simulated()
    rig_text = Path(args.rig).read_text() if args.rig else _builtin_text()
    if source == BUILTIN_SIM_RIG:
        console.print("rig: the built-in simulated rig (no --rig given)")
    else:
        console.print(f"rig: {source}{' with every device simulated' if args.sim else ''}")
    seed = args.seed if args.seed is not None else secrets.randbelow(2**31)
    specimens = _draw_specimens(config, seed, args.n)
    schedule = build_schedule(
        config, protocol.name, args.n, seed, [s.as_dict() for s in specimens] if specimens else None
    )
    if args.dry_run:
        console.print(_schedule_table(schedule, protocol.name))
        console.print("dry run: every trial is inside the workspace and speed caps; nothing moved")
        return 0

    if args.wire_sim:
        return _run_wire_sim(
            args,
            console,
            config,
            source,
            rig_text,
            protocol,
            seed,
            specimens or _draw_specimens(config.simulated(), seed, args.n),
            schedule,
            interactive,
        )
    prepared = prepare_run(
        config,
        source,
        rig_text,
        protocol.name,
        args.n,
        seed,
        args.out,
        # a person at the console needs the simulated rig at the pace of the wall clock
        realtime=args.realtime or (interactive and config.is_simulated),
        schedule=schedule,
        specimens=specimens,
        interactive=interactive,
    )
    console.print(f"session: {prepared.session.path}  seed {seed}")
    with prepared.session.locked():
        return _run(prepared, console, interactive)


def _run_wire_sim(
    args, console, config, source, rig_text, protocol, seed, specimens, schedule, interactive
) -> int:
    """Run with every real driver against its simulator, coupled by one simulated world."""
    console.print(
        "wire-level simulators: fake xArm controller on 127.0.0.2, sensor board on a "
        "pty, camera from a video file"
    )
    with wire_simulators(config, seed, specimens) as sims:
        prepared = prepare_run(
            sims.rig_config(),
            source,
            rig_text,
            protocol.name,
            args.n,
            seed,
            args.out,
            schedule=schedule,
            specimens=specimens,
            interactive=interactive,
            operator=sims.operator,
            hardware="wire-level simulators (fake xArm, pty board)",
        )
        console.print(f"session: {prepared.session.path}  seed {seed}")
        with prepared.session.locked():
            return _run(prepared, console, interactive)


def _console_wanted(args) -> bool:
    """The console by default in a terminal; headless when asked, piped, or in CI."""
    in_ci = os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")
    terminal = sys.stdin.isatty() and sys.stdout.isatty()
    return not args.headless and terminal and not in_ci


def _refuse_options_with_resume(args) -> None:
    given = [
        name
        for name, value in (
            ("--protocol", args.protocol),
            ("--n", args.n),
            ("--seed", args.seed),
            ("--rig", args.rig),
            ("--sim", args.sim),
            ("--dry-run", args.dry_run),
        )
        if value not in (None, False)
    ]
    if given:
        raise ConfigError(
            f"--resume continues a session as session.json recorded it; drop {', '.join(given)}"
        )


def _run(prepared: "PreparedRun", console: Console, interactive: bool) -> int:
    """Connect, run the trials under the console or the progress bar, close, report."""
    rig, runner, session = prepared.rig, prepared.runner, prepared.session
    total = len(prepared.schedule.trials)
    rig.connect()
    restore = _stop_on_signals(runner)
    try:
        if interactive:
            error = _run_console(runner)
        else:
            error = _run_headless(runner, console, total, total - len(runner.trials))
    finally:
        restore()
        problems = rig.close()
    for p in problems:
        console.print(f"[yellow]warning:[/] {p}")
    if runner.results:
        console.print(summary_table(runner.results))
    resume = f"rig run --resume {session.path}"
    if isinstance(error, RunStopped | RunFault):
        console.print(f"session: {session.path}")
        if isinstance(error, RunStopped):
            console.print(
                f"[yellow]stopped:[/] {error}; the arm is stopped and the outputs are safe. "
                f"Trials recorded so far are in {session.path}.",
                soft_wrap=True,
            )
        else:
            bug = error.__cause__ is not None and not isinstance(error.__cause__, RigError)
            console.print(
                f"[bold red]fault:[/] {error}; the arm is stopped, the outputs are safe and "
                "the journal records why"
                + (" (with the traceback: this is a bug, please report it)" if bug else "")
                + ".",
                soft_wrap=True,
            )
        console.print(f"To go on: {resume}", soft_wrap=True)
        return 130 if isinstance(error, RunStopped) else 1
    if error is not None:
        raise error
    failed = _failed_qa(runner.results)
    if failed:
        console.print(
            f"[yellow]QA:[/] trial {', '.join(map(str, failed))} failed the quality gate; "
            f"`{resume}` runs {'it' if len(failed) == 1 else 'them'} again",
            soft_wrap=True,
        )
    console.print(f"session: {session.path}")
    return 0


def _failed_qa(results) -> list[int]:
    latest = {r.index: r for r in results}  # a later attempt supersedes an earlier one
    return sorted(i for i, r in latest.items() if r.qa == "fail")


def _run_headless(runner: TrialRunner, console: Console, total: int, done: int):
    progress = HeadlessProgress(console, total, done)
    runner.observers.append(progress)
    outcome: dict = {}

    def work():
        try:
            runner.run()
        except BaseException as e:  # handed to the main thread, never swallowed
            outcome["error"] = e

    with progress:
        worker = threading.Thread(target=work, name="trial runner")
        worker.start()
        while worker.is_alive():
            worker.join(0.2)
    return outcome.get("error")


def _run_console(runner: TrialRunner):
    from protocols.console import OperatorConsole

    app = OperatorConsole(runner)
    try:
        app.run()
    finally:
        app.stop_runner("the console closed")
    return app.error


def _stop_on_signals(runner: TrialRunner):
    """SIGTERM and Ctrl-C stop the run safely; a second Ctrl-C forces the way out."""
    interrupts = []

    def on_signal(signum, _frame):
        if signum == signal.SIGINT:
            interrupts.append(signum)
            if len(interrupts) > 1:
                raise KeyboardInterrupt
        runner.request_stop("SIGTERM" if signum == signal.SIGTERM else "Ctrl-C")

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    return lambda: [signal.signal(s, h) for s, h in previous.items()]


@dataclass
class PreparedRun:
    """A session folder, a built (unconnected) rig and a runner ready to go."""

    rig: object
    runner: TrialRunner
    session: object
    schedule: object


def prepare_run(
    config,
    source: str,
    rig_text: str,
    protocol_name: str,
    n: int,
    seed: int,
    out: Path,
    realtime: bool = False,
    schedule=None,
    specimens=None,
    interactive: bool = False,
    operator=None,
    hardware: str | None = None,
) -> PreparedRun:
    """Draw the schedule, build the rig and open a new session: everything but running.

    `interactive`: a person at the console fires the release (the simulated operator
    only seats the tomatoes) and answers the runner's questions.
    """
    protocol = get_protocol(protocol_name)
    if specimens is None:
        specimens = _draw_specimens(config, seed, n)
    if schedule is None:
        schedule = build_schedule(
            config, protocol.name, n, seed, [s.as_dict() for s in specimens] if specimens else None
        )
    # `operator`: the simulated operator of the wire-level simulators
    rig = build_rig(config, seed, specimens, realtime=realtime, person=operator)
    _refuse_headless_person(config, protocol, interactive or operator is not None)
    if hardware is None:
        hardware = "simulated rig (SimWorld)" if config.is_simulated else "lab rig"
    session = create_session(
        out,
        protocol.name,
        {
            "seed": seed,
            "n": n,
            "rig_source": source,
            "rig_text": rig_text,
            "rig": config.model_dump(mode="json"),
            "simulated": config.is_simulated,
            "realtime": bool(realtime),
            "schedule": schedule.as_record(),
            "versions": _versions(),
            "git_commit": _git_commit(),
            "hardware": hardware,
        },
    )
    runner = TrialRunner(
        rig, protocol, schedule, session, interactive=interactive, auto_release=not interactive
    )
    return PreparedRun(rig, runner, session, schedule)


def resume_record(session) -> tuple:
    """The rig file, protocol, trial count and seed a session was recorded with."""
    record = session.record
    try:
        config = RigConfig.model_validate(record["rig"])
        protocol, n, seed = get_protocol(record["protocol"]), int(record["n"]), record["seed"]
    except (KeyError, TypeError, ValueError) as e:
        raise ConfigError(
            f"{session.path}/session.json lacks what a resume needs ({e}); it cannot be resumed"
        ) from None
    return config, protocol, n, seed


def prepare_resume(
    session, console: Console, realtime: bool = False, interactive: bool = False, wire=None
) -> "PreparedRun | None":
    """Rebuild a session's rig and schedule from session.json; None if nothing is left.

    `wire`: running wire-level simulators (`rig.factory.wire_simulators`) to resume a
    session recorded against them; their addresses replace the recorded ones.
    """
    config, protocol, n, seed = resume_record(session)
    if wire is not None:
        config = wire.rig_config()
        specimens = wire.specimens
    else:
        specimens = _draw_specimens(config, seed, n)
    schedule = build_schedule(
        config, protocol.name, n, seed, [s.as_dict() for s in specimens] if specimens else None
    )
    if _canonical(schedule.as_record()) != _canonical(session.record.get("schedule")):
        raise ConfigError(
            f"the schedule of {session.path} plans differently here than when it was "
            "recorded (different planner or versions, see session.json); resume it with "
            "the versions it was recorded with"
        )
    realtime = realtime or (interactive and config.is_simulated)
    person = wire.operator if wire is not None else None
    rig = build_rig(config, seed, specimens, realtime=realtime, person=person)
    _refuse_headless_person(config, protocol, interactive or rig.person is not None)
    plan = plan_resume(session, n)
    for name in plan.recovered:
        console.print(
            f"{name}: crashed mid-trial; kept as it is, recovered beside it as "
            f"{name.removesuffix('.mcap.partial')}.recovered.mcap (status crashed)"
        )
    for problem in plan.problems:
        console.print(f"[yellow]warning:[/] {problem}")
    if not plan.trials:
        console.print(
            f"nothing to resume: all {n} trials of {session.path} are recorded and passed QA"
        )
        return None
    session.journal.append(
        "session_resumed",
        trials=plan.trials,
        standing=plan.good,
        recovered=plan.recovered,
        pid=os.getpid(),
        versions=_versions(),
        git_commit=_git_commit(),
    )
    console.print(
        f"resuming {session.path}: trial {', '.join(map(str, plan.trials))} of {n} still to "
        f"run (seed {seed})"
    )
    runner = TrialRunner(
        rig,
        protocol,
        schedule,
        session,
        trials=plan.trials,
        interactive=interactive,
        auto_release=not interactive,
    )
    return PreparedRun(rig, runner, session, schedule)


def _refuse_headless_person(config, protocol, interactive: bool) -> None:
    if config.is_simulated or interactive or not protocol.needs_person:
        return
    raise ConfigError(
        f"the {protocol.name} protocol needs a person at the real rig "
        f"({' and '.join(protocol.operator_steps)} each trial), so it does not run headless; "
        "run `rig run` in a terminal, without --headless and outside CI, for the operator "
        "console (or add --sim to run the simulated rig with this rig file's limits)"
    )


def _canonical(value) -> str:
    return json.dumps(value, sort_keys=True)


def _draw_specimens(config, seed: int, n: int):
    if not config.is_simulated:
        return None
    from rig.sim import draw_specimens

    _, specimen_rng = seed_streams(seed)
    return draw_specimens(specimen_rng, config.sim, n)


def _schedule_table(schedule, protocol: str) -> Table:
    table = Table(title=f"{protocol}: {len(schedule.trials)} trials, seed {schedule.seed}")
    for col in (
        "trial",
        "dx mm",
        "dy mm",
        "dz mm",
        "speed mm/s",
        "duration s",
        "peak speed mm/s",
        "peak accel mm/s²",
        "planner",
    ):
        table.add_column(col, justify="right")
    for t in schedule.trials:
        p, traj = t.pull, t.pull_trajectory
        table.add_row(
            str(t.index),
            f"{p.dx_mm:g}",
            f"{p.dy_mm:.1f}",
            f"{p.dz_mm:.1f}",
            f"{p.speed_mm_s:.2f}",
            f"{traj.duration_s:.2f}",
            f"{traj.peak_speed_mm_s:.2f}",
            f"{traj.peak_acceleration_mm_s2:.0f}",
            traj.planner,
        )
    return table


def _builtin_text() -> str:
    from importlib import resources

    return resources.files("rig").joinpath("rigs/sim.toml").read_text()


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _git_commit() -> str:
    try:
        done = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).parent,
            timeout=5,
        )
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    return done.stdout.strip() if done.returncode == 0 else "unknown"
