"""What a session records about the software that made it: versions and the commit."""

import platform
import subprocess
from importlib import metadata
from pathlib import Path

# the packages whose versions decide what a trial's bytes are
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


def versions() -> dict[str, str]:
    """Python's version and each package's, "not installed" where one is missing."""
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def git_commit() -> str:
    """The suite's checkout commit, or "unknown" (an installed wheel, no git)."""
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
