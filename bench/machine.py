"""What every benchmark writes beside its figures: the machine, the Python, the commit.

The benchmarks compare ratios measured in one run, but a reader still needs to know on
what (a shared 2-core runner, a laptop) and at which commit they were measured.
"""

import os
import platform
from datetime import UTC, datetime
from pathlib import Path

from acquisition.provenance import git_commit


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> dict:
    return {
        "nproc": os.cpu_count(),
        "cpu": cpu_model(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "git_commit": git_commit(),
    }
