"""Simulated studies: many sessions of a protocol, each from its own recorded seed, in parallel.

A study plans a lab campaign on the simulated rig before anyone books the real one:
K sessions of N trials, each an ordinary session (`start_session`, a folder of its own
with its session.json, journal and trial files) whose seed is drawn from the study's
seed. The sessions are independent tasks, run with joblib on local processes or, with
a scheduler's address, on a Dask cluster (`rig.cluster`); each worker writes its
session into the study's `sessions/` folder, so on a cluster that folder must be on a
file system every worker writes to at the same path.

    from protocols.study import run_study

    study = run_study("slip", sessions=40, n=50, seed=1, out="studies", jobs=-1)
    study.path, study.totals()        # the study folder; outcomes over every trial

`study.json` records the protocol, the rig, the study seed, every session's seed and,
when the study ends, where each session is and what its trials came to. A session's
seed is all it takes to record it again (`rig run --protocol P --n N --seed S`).
"""

import json
import os
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from acquisition.provenance import git_commit, versions
from rig.config import RigConfig, RigFile, read_rig
from rig.errors import ConfigError

STUDY_FILE = "study.json"
FORMAT = "rig-study/1"
SEED_RANGE = 2**31


@dataclass
class SessionSummary:
    """What one session of a study came to."""

    index: int
    seed: int
    path: str
    trials: int
    results: dict[str, int]
    seconds: float
    error: str = ""  # why the session stopped early, if it did


@dataclass
class Study:
    """A study's folder, its seeds and (once run) its sessions' summaries."""

    path: Path
    protocol: str
    n: int
    seed: int
    seeds: list[int]
    sessions: list[SessionSummary] = field(default_factory=list)
    seconds: float = 0.0

    def totals(self) -> dict[str, int]:
        """Trial results over every session: successful_pick, failed_grasp, …"""
        out: Counter[str] = Counter()
        for s in self.sessions:
            out.update(s.results)
        return dict(out)


def session_seeds(seed: int, sessions: int) -> list[int]:
    """The seed of each session, drawn from the study's seed (numpy's SeedSequence)."""
    children = np.random.SeedSequence(seed).spawn(sessions)
    return [int(c.generate_state(1, np.uint32)[0]) % SEED_RANGE for c in children]


def run_study(
    protocol: str,
    sessions: int,
    n: int,
    *,
    seed: int = 0,
    out: str | Path = "studies",
    rig: RigConfig | RigFile | str | Path | None = None,
    simulate: bool = False,
    jobs: int = -1,
    scheduler: str | None = None,
    log=lambda line: None,
) -> Study:
    """Record `sessions` simulated sessions of `n` trials each into a new study folder.

    Args:
        protocol: an installed protocol's name.
        sessions: how many sessions; n: trials per session.
        seed: the study's seed; each session's is drawn from it and recorded.
        out: the folder that holds studies; a new `<UTC time>_<protocol>-study` is made.
        rig: a rig file (None: the built-in simulated rig); `simulate` simulates its devices.
        jobs: local worker processes (-1: every core).
        scheduler: a Dask scheduler's address: run the sessions on that cluster instead.
    """
    from joblib import Parallel, delayed

    if sessions < 1 or n < 1:
        raise ConfigError(f"a study needs at least 1 session of 1 trial, not {sessions} × {n}")
    rig_file = _rig_file(rig, simulate)
    if not rig_file.config.is_simulated:
        raise ConfigError(
            f"{rig_file.source} has real devices: a study runs on the simulated rig "
            "(simulate that rig's devices to keep its limits)"
        )
    from protocols.registry import get_protocol

    registered = get_protocol(protocol)  # an unknown protocol fails before any folder exists
    seeds = session_seeds(seed, sessions)
    study = Study(_new_folder(Path(out), registered.name), registered.name, n, seed, seeds)
    record = {
        "format": FORMAT,
        "protocol": registered.name,
        "sessions": sessions,
        "n": n,
        "seed": seed,
        "session_seeds": seeds,
        "rig_source": rig_file.source,
        "rig_text": rig_file.text,
        "versions": versions(),
        "git_commit": git_commit(),
        "started": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    _write(study.path, record)
    tasks = [
        delayed(record_session)(registered.name, n, s, i + 1, rig_file, study.path / "sessions")
        for i, s in enumerate(seeds)
    ]
    start = time.perf_counter()
    if scheduler:
        from rig.cluster import dask_backend

        with dask_backend(scheduler) as cores:
            log(f"{sessions} sessions on {scheduler} ({cores} worker threads)")
            study.sessions = Parallel(n_jobs=max(1, min(cores, sessions)))(tasks)
    else:
        workers = (os.cpu_count() or 1) if jobs < 0 else max(1, jobs)
        log(f"{sessions} sessions on {min(workers, sessions)} local process(es)")
        study.sessions = Parallel(n_jobs=min(workers, sessions))(tasks)
    study.seconds = round(time.perf_counter() - start, 2)
    record["finished"] = datetime.now(UTC).isoformat(timespec="seconds")
    record["seconds"] = study.seconds
    record["where"] = scheduler or f"local, jobs {jobs}"
    record["session_results"] = [asdict(s) for s in study.sessions]
    record["totals"] = study.totals()
    _write(study.path, record, replace=True)
    return study


def record_session(
    protocol: str, n: int, seed: int, index: int, rig: RigFile, out: Path
) -> SessionSummary:
    """One study task: a headless, unpaced session of `n` trials from `seed`."""
    from protocols.sessions import start_session
    from rig.errors import RigError

    start = time.perf_counter()
    run = start_session(protocol, n, rig=rig, seed=seed, out=out, realtime=False)
    error = ""
    try:
        run.run()
    except RigError as e:  # a fault ends this session, journalled there; the study goes on
        error = str(e)
    latest = {r.index: r for r in run.runner.results}  # a re-run supersedes an earlier attempt
    return SessionSummary(
        index=index,
        seed=seed,
        path=str(run.session.path),
        trials=len(latest),
        results=dict(Counter(r.result for r in latest.values())),
        seconds=round(time.perf_counter() - start, 2),
        error=error,
    )


def _rig_file(rig, simulate: bool) -> RigFile:
    if isinstance(rig, RigConfig):
        rig = RigFile(rig, rig.name, "")
    elif not isinstance(rig, RigFile):
        rig = read_rig(rig)
    return rig.simulated() if simulate else rig


def _new_folder(parent: Path, protocol: str) -> Path:
    parent = parent.resolve()  # workers elsewhere write to the same absolute path
    parent.mkdir(parents=True, exist_ok=True)
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    for k in range(1, 1000):
        path = parent / (f"{stamp}_{protocol}-study" + (f"-{k}" if k > 1 else ""))
        try:
            path.mkdir()
        except FileExistsError:
            continue
        return path
    raise ConfigError(f"could not make a new study folder in {parent}")


def _write(folder: Path, record: dict, replace: bool = False) -> None:
    path = folder / STUDY_FILE
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=1) + "\n")
    if not replace and path.exists():
        raise ConfigError(f"{path} exists already")
    os.replace(tmp, path)
