"""`rig study`: many simulated sessions of a protocol, in parallel, each from its own seed."""

import argparse
from pathlib import Path

from rich.console import Console

from rig.commandline import Command
from rig.errors import ConfigError

DESCRIPTION = (
    "Record --sessions simulated sessions of --n trials each, every one from its own seed "
    "drawn from --seed and recorded in study.json, on local processes (--jobs) or a Dask "
    "cluster (--scheduler): a lab campaign planned before the rig is booked. Each "
    "session is an ordinary session folder under STUDY/sessions/."
)


def _arguments(study: argparse.ArgumentParser) -> None:
    study.add_argument("--protocol", required=True, help="an installed protocol")
    study.add_argument("--sessions", type=int, required=True, help="number of sessions")
    study.add_argument("--n", type=int, required=True, help="trials per session")
    study.add_argument(
        "--seed", type=int, help="the study's seed (default: drawn and recorded)"
    )
    study.add_argument("--rig", type=Path, help="rig file (default: the built-in simulated rig)")
    study.add_argument(
        "--sim", action="store_true", help="simulate every device of --rig (its limits stay)"
    )
    study.add_argument(
        "--out",
        type=Path,
        default=Path("studies"),
        help="folder that holds studies (default: studies/); on a cluster, a folder every "
        "worker writes to at the same path",
    )
    study.add_argument(
        "--jobs", type=int, default=-1, help="local processes (-1: every core)"
    )
    study.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the sessions on this Dask scheduler's cluster, e.g. tcp://host:8786 "
        "(default: $RIG_DASK_SCHEDULER, else local processes; needs the cluster extra)",
    )


def _study(args: argparse.Namespace, console: Console) -> int:
    from protocols.sessions import new_seed
    from protocols.study import run_study
    from rig.cluster import ENV, require_dask, scheduler_address

    if args.sessions < 1 or args.n < 1:
        raise ConfigError("--sessions and --n must each be at least 1")
    if args.jobs == 0:
        raise ConfigError("--jobs is a number of processes (-1: every core), not 0")
    if args.seed is not None and args.seed < 0:
        raise ConfigError(f"--seed is a whole number of 0 or more, not {args.seed}")
    scheduler = scheduler_address(args.scheduler)
    if scheduler:
        require_dask()
        source = "--scheduler" if args.scheduler else f"${ENV}"
        console.print(f"sessions on the Dask cluster at {scheduler} ({source})")
    seed = args.seed if args.seed is not None else new_seed()
    log = lambda line: console.print(line, markup=False)  # noqa: E731
    study = run_study(
        args.protocol,
        args.sessions,
        args.n,
        seed=seed,
        out=args.out,
        rig=args.rig,
        simulate=args.sim,
        jobs=args.jobs,
        scheduler=scheduler,
        log=log,
    )
    console.print(summary(study))
    failed = [s for s in study.sessions if s.error]
    for s in failed:
        console.print(f"[yellow]session {s.index} stopped early:[/] {s.error}", soft_wrap=True)
    console.print(f"study: {study.path}  seed {seed}  ({study.seconds:.1f} s)")
    return 1 if failed else 0


def summary(study):
    """One row per session: its seed, trials and results; a total row."""
    from rich.table import Table

    kinds = sorted({k for s in study.sessions for k in s.results})
    table = Table(title=f"{study.protocol}: {len(study.sessions)} sessions × {study.n} trials")
    for col in ("session", "seed", "trials", *kinds, "s"):
        table.add_column(col, justify="right")
    for s in study.sessions:
        cells = [str(s.results.get(k, 0)) for k in kinds]
        table.add_row(str(s.index), str(s.seed), str(s.trials), *cells, f"{s.seconds:.1f}")
    totals = study.totals()
    table.add_row(
        "all", "", str(sum(s.trials for s in study.sessions)),
        *[str(totals.get(k, 0)) for k in kinds], "",
    )  # fmt: skip
    return table


STUDY = Command(
    name="study",
    help="many simulated sessions in parallel, each from its own recorded seed",
    description=DESCRIPTION,
    arguments=_arguments,
    run=_study,
)
