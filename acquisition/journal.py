"""The session journal: append-only JSON lines, each fsynced before the call returns."""

import json
import os
from datetime import UTC, datetime
from pathlib import Path


class Journal:
    """Trial started / finished / aborted, file hashes, operator actions, faults."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def append(self, kind: str, **fields) -> dict:
        entry = {"time": datetime.now(UTC).isoformat(timespec="milliseconds"), "kind": kind}
        entry.update(fields)
        line = json.dumps(entry, sort_keys=False) + "\n"
        fd = os.open(self.path, os.O_RDWR | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            size = os.fstat(fd).st_size
            if size and os.pread(fd, 1, size - 1) != b"\n":
                line = "\n" + line  # a crash tore the last line: never glue onto it
            os.write(fd, line.encode())
            os.fsync(fd)
        finally:
            os.close(fd)
        return entry

    def entries(self) -> list[dict]:
        """Every complete line; a torn last line (a crash mid-write) is skipped."""
        if not self.path.exists():
            return []
        out = []
        for line in self.path.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                continue
        return out
