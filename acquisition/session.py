"""Session folders: `sessions/<UTC time>_<protocol>/` with session.json and the journal.

Nothing here ever overwrites or deletes: a new session always gets a new folder, and a
re-run of a trial is a new file. Trial k's first attempt is `trial-000k.mcap`, its n-th
`trial-000k.rN.mcap`; the newest finished attempt supersedes the older ones, which stay
on disk (the journal says which file superseded which).
"""

import fcntl
import os
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from acquisition.journal import Journal
from acquisition.record import SessionRecord, parse_record
from rig.errors import ConfigError, RecordingError
from rig.folders import check_writable

SESSION_FILE = "session.json"
# trial-0003.mcap, trial-0003.r2.mcap, trial-0003.r2.mcap.partial, trial-0003.recovered.mcap
_TRIAL_NAME = re.compile(r"^trial-(\d{4})(?:\.r(\d+))?\.(mcap|mcap\.partial|recovered\.mcap)$")


@dataclass(frozen=True)
class TrialAttempt:
    """One file of one attempt at a trial: finished, crashed (`partial`) or `recovered`."""

    index: int
    attempt: int
    path: Path

    @property
    def state(self) -> str:
        """`finished`, `partial` or `recovered`."""
        name = self.path.name
        if name.endswith(".partial"):
            return "partial"
        return "recovered" if name.endswith(".recovered.mcap") else "finished"


def parse_trial_name(name: str) -> tuple[int, int, str] | None:
    """(trial index, attempt, kind) of a trial file name; None for anything else."""
    m = _TRIAL_NAME.match(name)
    if m is None:
        return None
    return int(m[1]), int(m[2] or 1), m[3]


@dataclass
class Session:
    """An open session folder."""

    path: Path
    record: SessionRecord

    @property
    def journal(self) -> Journal:
        return Journal(self.path / "journal.jsonl")

    def trial_path(self, index: int, attempt: int = 1) -> Path:
        """Where attempt `attempt` of trial `index` is (or will be) finished."""
        suffix = "" if attempt == 1 else f".r{attempt}"
        return self.path / f"trial-{index:04d}{suffix}.mcap"

    def attempts(self, index: int | None = None) -> list[TrialAttempt]:
        """Every trial file on disk (of trial `index`), in trial and attempt order."""
        out = []
        for p in self.path.glob("trial-*"):
            parsed = parse_trial_name(p.name)
            if parsed and (index is None or parsed[0] == index):
                out.append(TrialAttempt(parsed[0], parsed[1], p))
        order = {"finished": 0, "partial": 1, "recovered": 2}
        return sorted(out, key=lambda a: (a.index, a.attempt, order[a.state]))

    def next_attempt(self, index: int) -> int:
        """The number of a new attempt at trial `index`: after every one on disk."""
        return max((a.attempt for a in self.attempts(index)), default=0) + 1

    def next_trial_path(self, index: int) -> Path:
        """The file for a new attempt at trial `index`: never one that exists in any form."""
        return self.trial_path(index, self.next_attempt(index))

    def latest_attempt(self, index: int) -> TrialAttempt | None:
        """The newest attempt at trial `index`, crashed or not."""
        attempts = self.attempts(index)
        return attempts[-1] if attempts else None

    def trial_files(self) -> list[Path]:
        """Per trial, its newest finished file: the one that supersedes the others."""
        newest: dict[int, Path] = {}
        for a in self.attempts():
            if a.state == "finished":
                newest[a.index] = a.path  # attempts come in order: the last one wins
        return [newest[i] for i in sorted(newest)]

    def superseded_files(self) -> list[Path]:
        """Finished files that a newer finished attempt at the same trial supersedes."""
        current = set(self.trial_files())
        return [a.path for a in self.attempts() if a.state == "finished" and a.path not in current]

    def partials(self) -> list[Path]:
        """Trial files a crash left unfinished."""
        return [a.path for a in self.attempts() if a.state == "partial"]

    @contextmanager
    def locked(self) -> Iterator["Session"]:
        """Hold the session for one `rig run` at a time; the lock dies with the process."""
        fd = os.open(self.path / SESSION_FILE, os.O_RDONLY)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise RecordingError(
                    f"{self.path} is in use by another `rig run`; let it finish or stop it "
                    "(Ctrl-C) before resuming this session"
                ) from None
            yield self
        finally:
            os.close(fd)


def check_sessions_folder(parent: Path) -> Path:
    """Refuse a folder that cannot hold new session folders, before anything is made."""
    parent = Path(parent)
    if (parent / SESSION_FILE).exists():
        raise ConfigError(
            f"{parent} is itself a session (it holds {SESSION_FILE}); sessions go into the "
            "folder that holds sessions, e.g. its parent"
        )
    if parent.exists() and not parent.is_dir():
        raise ConfigError(f"{parent} is a file, not a folder for sessions")
    return check_writable(parent, "the folder for sessions")


def create_session(parent: Path, record: SessionRecord) -> Session:
    """Make a new session folder under `parent` and write its start record."""
    parent = check_sessions_folder(parent)
    parent.mkdir(parents=True, exist_ok=True)
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    for n in range(1, 1000):
        name = f"{stamp}_{record.protocol}" + (f"-{n}" if n > 1 else "")
        try:
            (parent / name).mkdir()
        except FileExistsError:
            continue
        path = parent / name
        break
    else:
        raise RecordingError(f"could not create a new session folder in {parent}")
    _write_new(path / SESSION_FILE, record.to_json())
    return Session(path, record)


def open_session(path: Path) -> Session:
    """Open an existing session folder for reading."""
    path = Path(path)
    file = path / SESSION_FILE
    if not file.exists():
        raise ConfigError(f"{path} is not a session folder (no {SESSION_FILE}){_inside(path)}")
    return Session(path, parse_record(file.read_text(), file))


def _inside(path: Path) -> str:
    """The session folders just inside `path`, as a hint: `rig run --out DIR` makes its
    session in a new folder inside DIR, and DIR is an easy thing to pass by mistake."""
    try:
        found = sorted(p for p in path.iterdir() if (p / SESSION_FILE).is_file())
    except OSError:
        return ""
    if not found:
        return ""
    shown = ", ".join(str(p) for p in found[:3]) + (" …" if len(found) > 3 else "")
    return f"; the session folders inside it: {shown} (give those, e.g. {path}/*/)"


def _write_new(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    try:
        os.write(fd, text.encode())
        os.fsync(fd)
    finally:
        os.close(fd)
