"""Output folders: refuse one that cannot take new files before anything is written.

A command that will write (a session, a dataset, a model, plots, labels) checks its
folder first, so that a read-only or misnamed folder is one line and exit 2, never a
traceback half-way through. The folder need not exist yet: its nearest existing parent
must then be a folder that can take new files.

The file mode is checked as well as `os.access`, because root passes every access check:
a folder a person made read-only (`chmod a-w`) is read-only for the suite even when it
runs as root, and a file system mounted read-only is read-only for everyone.
"""

import os
import stat
from pathlib import Path

from rig.errors import ConfigError

_ANY_WRITE = stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH


def check_writable(folder: Path, what: str) -> Path:
    """Return `folder` if new files can go into it (it may not exist yet), else ConfigError.

    `what` names the folder for the message (`--out`, `the session folder`).
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"{what} {folder} is a file, not a folder")
    existing = folder
    while not existing.exists():
        parent = existing.parent
        if parent == existing:
            break
        existing = parent
    if not existing.is_dir():
        raise ConfigError(f"{what} {folder} cannot be made: {existing} is a file, not a folder")
    problem = read_only(existing)
    if problem:
        place = "" if existing == folder else f" (it would be made in {existing})"
        raise ConfigError(
            f"{what} {folder} is not writable{place}: {problem}; choose a folder you may "
            "write to, or change its permissions"
        )
    return folder


def read_only(folder: Path) -> str | None:
    """Why new files cannot go into the existing `folder`, or None when they can."""
    try:
        if os.statvfs(folder).f_flag & os.ST_RDONLY:
            return "its file system is mounted read-only"
        mode = folder.stat().st_mode
    except OSError as e:
        return e.strerror or str(e)
    if not mode & _ANY_WRITE:
        return "it is read-only (no write permission for anyone)"
    if not os.access(folder, os.W_OK | os.X_OK):
        return "you have no permission to write in it"
    return None
