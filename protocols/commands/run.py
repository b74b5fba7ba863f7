"""`rig run`: draw the schedule, open a session, run the trials, print the summary.

Also `rig run --resume SESSION`, `--dry-run`, `--wire-sim`, and the choice between the
operator console and the headless progress bar. The work is the session API's
(`protocols.sessions`); this module words it for the command line. Every way out leaves
the rig stopped and safe and says how to go on.
"""

import argparse
import os
import sys
from collections.abc import Callable
from functools import partial
from pathlib import Path

from rich.console import Console
from rich.markup import escape

from rig.commandline import Command
from rig.errors import ConfigError

DESCRIPTION = (
    "Run N trials of a protocol; each run makes a new session folder under --out and "
    "never overwrites anything. In a terminal it opens the operator console; --headless "
    "(or no terminal, or CI) shows a progress bar instead."
)


def _arguments(run: argparse.ArgumentParser) -> None:
    run.add_argument("--protocol", help="an installed protocol (`rig protocols` lists them)")
    run.add_argument("--n", type=int, help="number of trials")
    run.add_argument("--rig", type=Path, help="rig file (default: the built-in simulated rig)")
    run.add_argument(
        "--sim",
        action="store_true",
        help="simulate every device (with --rig: that rig's motion and limits)",
    )
    run.add_argument(
        "--wire-sim",
        action="store_true",
        help="run the real drivers against simulators on their real transports "
        "(fake xArm controller on 127.0.0.2, sensor board on a pty, camera from a file)",
    )
    run.add_argument("--seed", type=int, help="session seed (default: drawn and recorded)")
    run.add_argument(
        "--out",
        type=Path,
        default=Path("sessions"),
        help="folder that holds session folders (default: sessions/)",
    )
    run.add_argument(
        "--dry-run",
        action="store_true",
        help="print each trial's pull, duration and peaks; move and record nothing",
    )
    run.add_argument(
        "--realtime",
        action="store_true",
        help="pace the simulated rig to the wall clock (the console always does)",
    )
    run.add_argument(
        "--headless",
        action="store_true",
        help="no console: a progress bar, and the simulated operator on the simulated rig",
    )
    run.add_argument(
        "--live",
        type=int,
        nargs="?",
        const=8765,
        metavar="PORT",
        help="serve the streams to Foxglove while recording, on ws://127.0.0.1:PORT "
        "(default 8765; 0: any free port); paces the simulated rig to the wall clock",
    )
    run.add_argument(
        "--resume",
        type=Path,
        metavar="SESSION",
        help="continue SESSION's schedule from its first trial not completed",
    )
    run.add_argument(
        "--classifier",
        type=Path,
        metavar="MODEL",
        help="classify every /board sample online with MODEL (a folder `rig analyze train` "
        "wrote): /grasp_state in each trial file, a state strip in the console, and the "
        "live state for protocols that react to it (pick-assist)",
    )


# what `--classifier MODEL` becomes: the composition root (rig_suite) supplies the loader,
# since protocols never imports analysis
ClassifierLoader = Callable[[Path], object]


def _classifier(args: argparse.Namespace, load_classifier: ClassifierLoader | None):
    if getattr(args, "classifier", None) is None:
        return None
    if load_classifier is None:
        raise ConfigError(
            "--classifier needs the analysis package's model loader, which the `rig` "
            "command supplies; run it as `rig run`"
        )
    return load_classifier(args.classifier)


def _run(
    args: argparse.Namespace, console: Console, load_classifier: ClassifierLoader | None = None
) -> int:
    from protocols.commands.execute import execute

    interactive = console_wanted(args)
    classifier = _classifier(args, load_classifier)
    if classifier is not None:
        console.print(f"classifier: {classifier.name}, on every /board sample", markup=False)
    if args.resume is not None:
        return _resume(args, console, interactive, classifier)
    if args.protocol is None or args.n is None:
        raise ConfigError(
            "--protocol and --n are needed to start a session (or --resume SESSION to continue one)"
        )
    if args.n < 1:
        raise ConfigError(f"--n must be at least 1, got {args.n}")
    if args.seed is not None and not 0 <= args.seed < 2**63:
        raise ConfigError(f"--seed is a whole number from 0 to 2**63 - 1, not {args.seed}")
    if args.sim and args.wire_sim:
        raise ConfigError("--sim and --wire-sim are two different simulations: give one")
    from acquisition.session import check_sessions_folder
    from protocols.registry import get_protocol
    from protocols.sessions import (
        new_seed,
        plan_session,
        protocol_rig,
        session_specimens,
        start_session,
    )
    from rig.config import BUILTIN_SIM_RIG, read_rig
    from rig.factory import wire_simulators

    if not args.dry_run:
        check_sessions_folder(args.out)
    rig_file = read_rig(args.rig)
    if args.sim:
        rig_file = rig_file.simulated()
    seed = args.seed if args.seed is not None else new_seed()
    # an unknown protocol is one line before anything starts
    rig_file = protocol_rig(rig_file, get_protocol(args.protocol).spec)
    if args.wire_sim:
        limits = (
            "the built-in simulated rig's limits"
            if rig_file.source == BUILTIN_SIM_RIG
            else f"the limits of {rig_file.source}"
        )
        console.print(
            f"rig: every real driver against its simulator (--wire-sim), with {limits}: fake "
            "xArm controller on 127.0.0.2, sensor board on a pty, camera from a video file",
            markup=False,
        )
    elif rig_file.source == BUILTIN_SIM_RIG:
        console.print("rig: the built-in simulated rig (no --rig given)")
    else:
        sim = " with every device simulated" if args.sim else ""
        console.print(f"rig: {rig_file.source}{sim}", markup=False)
    if args.dry_run:
        schedule = plan_session(args.protocol, args.n, rig_file, seed)
        console.print(schedule_table(schedule, args.protocol))
        console.print("dry run: every trial is inside the workspace and speed caps; nothing moved")
        return 0
    if args.wire_sim:
        specimens = session_specimens(rig_file.config.simulated(), seed, args.n)
        with wire_simulators(rig_file.config, seed, specimens) as sims:
            run = _start(
                start_session, args, rig_file, seed, interactive, wire=sims, classifier=classifier
            )
            console.print(f"session: {run.session.path}  seed {seed}", markup=False)
            _say_live(run, console)
            return execute(run, console, interactive)
    run = _start(start_session, args, rig_file, seed, interactive, classifier=classifier)
    console.print(f"session: {run.session.path}  seed {seed}", markup=False)
    with run:
        _say_live(run, console)
        return execute(run, console, interactive)


def _start(
    start_session, args, rig_file, seed: int, interactive: bool, wire=None, classifier=None
):
    from protocols.sessions import NeedsPersonError

    try:
        return start_session(
            args.protocol,
            args.n,
            rig=rig_file,
            seed=seed,
            out=args.out,
            realtime=args.realtime or None,  # not asked: paced only for a person at the console
            console=interactive,
            wire=wire,
            live=args.live,
            classifier=classifier,
        )
    except NeedsPersonError as e:
        raise ConfigError(
            f"{e}. So it does not run headless: run `rig run` in a terminal, without "
            "--headless and outside CI, for the operator console (or add --sim to run the "
            "simulated rig with this rig file's limits)"
        ) from None


def _resume(
    args: argparse.Namespace, console: Console, interactive: bool, classifier=None
) -> int:
    from acquisition import open_session
    from protocols.commands.execute import execute
    from protocols.sessions import recorded_rig, resume_session, session_specimens
    from rig.factory import wire_simulators

    _refuse_options_with_resume(args)
    if not args.wire_sim:
        realtime = args.realtime or None  # not asked: paced only for a person at the console
        with resume_session(
            args.resume,
            realtime=realtime,
            console=interactive,
            live=args.live,
            classifier=classifier,
        ) as run:
            return _go_on(run, console, interactive, execute)
    session = open_session(args.resume)
    record = session.record
    config = recorded_rig(session)
    specimens = session_specimens(config.simulated(), record.seed, record.n)
    with (
        wire_simulators(config, record.seed, specimens) as sims,
        resume_session(args.resume, console=interactive, wire=sims, classifier=classifier) as run,
    ):
        return _go_on(run, console, interactive, execute)


def _say_live(run, console: Console) -> None:
    if run.live is not None:
        from protocols.live_view import LAYOUT

        console.print(
            f"live view: {run.live.url} (Foxglove: open a connection, Foxglove WebSocket; "
            f"the rig's layout is {LAYOUT})",
            soft_wrap=True,
        )


def _go_on(run, console: Console, interactive: bool, execute) -> int:
    plan, record = run.resumed, run.session.record
    for name in plan.recovered:
        kept = name.removesuffix(".mcap.partial")
        console.print(
            f"{name}: crashed mid-trial; kept as it is, recovered beside it as "
            f"{kept}.recovered.mcap (status crashed)",
            markup=False,
        )
    for problem in plan.problems:
        console.print(f"[yellow]warning:[/] {escape(problem)}", soft_wrap=True)
    if not run.remaining:
        console.print(
            f"nothing to resume: all {record.n} trials of {run.session.path} are recorded "
            "and passed QA",
            markup=False,
        )
        return 0
    console.print(
        f"resuming {run.session.path}: trial {', '.join(map(str, run.remaining))} of "
        f"{record.n} still to run (seed {record.seed})",
        markup=False,
    )
    _say_live(run, console)
    return execute(run, console, interactive)


def console_wanted(args: argparse.Namespace) -> bool:
    """The console by default in a terminal; headless when asked, piped, or in CI."""
    in_ci = os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")
    terminal = sys.stdin.isatty() and sys.stdout.isatty()
    return not args.headless and terminal and not in_ci


def _refuse_options_with_resume(args: argparse.Namespace) -> None:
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


def schedule_table(schedule, protocol: str):
    """The dry run's table: one row per trial, its pull and what the planner made of it."""
    from rich.table import Table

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


def run_command(load_classifier: ClassifierLoader | None = None) -> Command:
    """`rig run`, with the loader that turns `--classifier MODEL` into a classifier.

    `rig_suite` passes `analysis.online.load_online`; without one, `--classifier` says so.
    """
    return Command(
        name="run",
        help="run a protocol and record one MCAP file per trial",
        description=DESCRIPTION,
        arguments=_arguments,
        run=partial(_run, load_classifier=load_classifier),
    )


RUN = run_command()
