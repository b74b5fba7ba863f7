"""Session folders: `sessions/<UTC time>_<protocol>/` with session.json and the journal.

Nothing here ever overwrites or deletes: a new session always gets a new folder.
"""

import json
import os
import uuid
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from acquisition.journal import Journal
from rig.errors import ConfigError, RecordingError

SESSION_FILE = "session.json"


@dataclass
class Session:
    """An open session folder."""

    path: Path
    record: dict

    @property
    def journal(self) -> Journal:
        return Journal(self.path / "journal.jsonl")

    def trial_path(self, index: int) -> Path:
        return self.path / f"trial-{index:04d}.mcap"

    def trial_files(self) -> list[Path]:
        return sorted(self.path.glob("trial-[0-9][0-9][0-9][0-9].mcap"))


def create_session(parent: Path, protocol: str, record: dict) -> Session:
    """Make a new session folder under `parent` and write its start record."""
    parent = Path(parent)
    if (parent / SESSION_FILE).exists():
        raise ConfigError(
            f"{parent} is itself a session (it holds {SESSION_FILE}); give --out the folder "
            "that holds sessions, e.g. its parent"
        )
    if parent.exists() and not parent.is_dir():
        raise ConfigError(f"--out {parent} is a file, not a folder")
    parent.mkdir(parents=True, exist_ok=True)
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    for n in range(1, 1000):
        name = f"{stamp}_{protocol}" + (f"-{n}" if n > 1 else "")
        try:
            (parent / name).mkdir()
        except FileExistsError:
            continue
        path = parent / name
        break
    else:
        raise RecordingError(f"could not create a new session folder in {parent}")
    record = {
        "uid": str(uuid.uuid4()),
        "protocol": protocol,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        **record,
    }
    _write_new(path / SESSION_FILE, json.dumps(record, indent=2) + "\n")
    return Session(path, record)


def open_session(path: Path) -> Session:
    """Open an existing session folder for reading."""
    path = Path(path)
    file = path / SESSION_FILE
    if not file.exists():
        raise ConfigError(f"{path} is not a session folder (no {SESSION_FILE})")
    return Session(path, json.loads(file.read_text()))


def _write_new(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    try:
        os.write(fd, text.encode())
        os.fsync(fd)
    finally:
        os.close(fd)
