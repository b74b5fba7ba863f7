"""`rig run`: draw the schedule, open a session, run the trials, print the summary."""

import platform
import secrets
import signal
import subprocess
import threading
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from rich.console import Console
from rich.table import Table

from acquisition import create_session
from protocols import RunStopped, TrialRunner, build_schedule, get_protocol, seed_streams
from protocols.progress import HeadlessProgress, summary_table
from rig.config import BUILTIN_SIM_RIG, load_rig
from rig.errors import ConfigError
from rig.factory import build_rig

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

    prepared = prepare_run(
        config,
        source,
        rig_text,
        protocol.name,
        args.n,
        seed,
        args.out,
        realtime=args.realtime,
        schedule=schedule,
        specimens=specimens,
    )
    rig, session = prepared.rig, prepared.session
    console.print(f"session: {session.path}  seed {seed}")
    progress = HeadlessProgress(console, args.n)
    runner = prepared.runner
    runner.observers.append(progress)
    outcome: dict = {}

    def work():
        try:
            outcome["results"] = runner.run()
        except BaseException as e:  # handed to the main thread, never swallowed
            outcome["error"] = e

    rig.connect()
    previous = signal.signal(signal.SIGTERM, lambda *_: runner.request_stop("SIGTERM"))
    try:
        with progress:
            worker = threading.Thread(target=work, name="trial runner")
            worker.start()
            while worker.is_alive():
                try:
                    worker.join(0.2)
                except KeyboardInterrupt:
                    runner.request_stop("Ctrl-C")
    finally:
        signal.signal(signal.SIGTERM, previous)
        problems = rig.close()
    for p in problems:
        console.print(f"[yellow]warning:[/] {p}")
    if runner.results:
        console.print(summary_table(runner.results))
    console.print(f"session: {session.path}")
    error = outcome.get("error")
    if isinstance(error, RunStopped):
        console.print(
            f"[yellow]stopped:[/] {error}; the arm is stopped and the outputs are safe. "
            f"Trials recorded so far are in {session.path}."
        )
        return 130
    if error is not None:
        raise error
    return 0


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
) -> PreparedRun:
    """Draw the schedule, build the rig and open a new session: everything but running."""
    protocol = get_protocol(protocol_name)
    if specimens is None:
        specimens = _draw_specimens(config, seed, n)
    if schedule is None:
        schedule = build_schedule(
            config, protocol.name, n, seed, [s.as_dict() for s in specimens] if specimens else None
        )
    rig = build_rig(config, seed, specimens, realtime=realtime)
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
            "hardware": "simulated rig (SimWorld)" if config.is_simulated else "lab rig",
        },
    )
    runner = TrialRunner(rig, protocol, schedule, session)
    return PreparedRun(rig, runner, session, schedule)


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
