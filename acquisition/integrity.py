"""Is a trial file what the recorder wrote? Each attempt's state, from the journal and MCAP's CRCs.

Every command that reads a trial asks here first, so that nothing corrupt passes
silently. A file is *intact* when its sha256 equals the one the journal recorded when
it was finished (where the journal has one), and MCAP's own checks hold: the structure
parses to the end, every chunk's CRC, the data section's CRC (files written since the
recorder enabled it) and the summary's CRC. Otherwise it is *corrupt*, and the check
says what failed.

The state of one attempt's file, as `rig inspect` shows it:

- `good`: intact, the trial's newest attempt, recorded complete and passed QA;
- `superseded`: intact, and a newer attempt at the same trial stands for it;
- `corrupt`: its bytes are not what was recorded (or cannot be read at all);
- `crashed`: the recording never finished (a `.partial`, maybe with a recovered copy);
- `aborted`, `failed-qa`: intact and newest, but the recording was aborted or failed
  the quality gate, so the trial is to be run again.

A trial has a good attempt when its newest attempt is `good`.
"""

import hashlib
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, cast

from mcap.records import Chunk, Footer, Metadata
from mcap.stream_reader import StreamReader, breakup_chunk

from acquisition.session import TrialAttempt
from rig.errors import RecordingError

if TYPE_CHECKING:
    from acquisition.session import Session

GOOD, SUPERSEDED, CORRUPT, CRASHED = "good", "superseded", "corrupt", "crashed"
ABORTED, FAILED_QA = "aborted", "failed-qa"
STATES = (GOOD, SUPERSEDED, CORRUPT, CRASHED, ABORTED, FAILED_QA)
# a file ends in the footer's summary CRC (4 bytes) and the closing magic (8): the summary
# CRC covers everything from the summary's start up to that field
_MAGIC_BYTES, _CRC_BYTES = 8, 4
# a damaged chunk header may claim any size; no chunk the recorder writes comes near this
MAX_CHUNK_BYTES = 256 << 20


class CorruptTrialError(RecordingError):
    """A trial file is not what the recorder wrote; `problem` says what failed."""

    def __init__(self, path: Path, problem: str) -> None:
        super().__init__(f"{Path(path).name} is corrupt: {problem}")
        self.path = Path(path)
        self.problem = problem


@dataclass(frozen=True)
class FileCheck:
    """What one file's bytes say: intact or not, its sha256 and its metadata records."""

    path: Path
    problem: str | None = None  # None: intact
    sha256: str | None = None
    journal_sha256: str | None = None  # None: the journal has no hash for it
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)

    @property
    def intact(self) -> bool:
        return self.problem is None

    @property
    def outcome(self) -> dict[str, str]:
        return self.metadata.get("outcome", {})

    def raise_if_corrupt(self) -> "FileCheck":
        if self.problem is not None:
            raise CorruptTrialError(self.path, self.problem)
        return self


def check_file(path: Path, journal_sha256: str | None = None) -> FileCheck:
    """Is the file at `path` intact? Never raises for a damaged file: that is the answer.

    With the journal's sha256 the bytes are compared with it (equal bytes are the file the
    recorder finished, so nothing more is read but the metadata); without one, every
    record is parsed and every CRC checked.
    """
    path = Path(path)
    expected = journal_sha256 or None
    try:
        size = path.stat().st_size
    except OSError as e:
        return FileCheck(path, f"cannot be opened ({e.strerror or e})", None, expected)
    if size == 0:
        return FileCheck(path, "is empty (0 bytes)", hashlib.sha256().hexdigest(), expected)
    if expected is not None:
        try:
            sha256 = file_sha256(path)
        except OSError as e:
            return FileCheck(path, f"cannot be read ({e.strerror or e})", None, expected)
        if sha256 != expected:
            problem = "its sha256 differs from the one the journal recorded when it was finished"
            return FileCheck(path, problem, sha256, expected)
        try:
            return FileCheck(path, None, sha256, expected, _metadata(path))
        except RecordingError as e:  # the journal hashed a file that never was whole
            return FileCheck(path, str(e), sha256, expected)
    return _scan(path, size)


def _metadata(path: Path) -> dict[str, dict[str, str]]:
    from acquisition.reader import open_trial

    return open_trial(path).metadata


def _scan(path: Path, size: int) -> FileCheck:
    """Parse every record, check every CRC, hash every byte."""
    metadata: dict[str, dict[str, str]] = {}
    footer: Footer | None = None
    problem = None
    try:
        f = open(path, "rb")  # noqa: SIM115 - closed below, once the tail is hashed
    except OSError as e:
        return FileCheck(path, f"cannot be opened ({e.strerror or e})")
    hashing = _HashingReader(f)
    with f:
        try:
            # mcap types its stream as IO[bytes]; it calls only what _HashingReader has
            stream = cast(IO[bytes], hashing)
            for record in StreamReader(stream, emit_chunks=True, validate_crcs=True).records:
                if isinstance(record, Chunk):
                    _check_chunk(record)
                elif isinstance(record, Metadata):
                    metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Footer):
                    footer = record
        except OSError as e:
            return FileCheck(path, f"cannot be read ({e.strerror or e})")
        except Exception as e:  # noqa: BLE001 - any failure to parse is damage, and is named
            problem = f"its MCAP structure is damaged at byte {hashing.count} ({_one_line(e)})"
        trailing = hashing.drain()
    if problem is None and trailing:
        problem = f"{trailing} bytes follow the end of the MCAP file"
    if problem is None and footer is not None:
        problem = _summary_problem(path, footer, size)
    return FileCheck(path, problem, hashing.hexdigest(), None, metadata if problem is None else {})


def _check_chunk(chunk: Chunk) -> None:
    """Decompress a chunk, check its CRC and parse the records inside it."""
    if chunk.uncompressed_size > MAX_CHUNK_BYTES:
        raise ValueError(f"a chunk claims {chunk.uncompressed_size} bytes uncompressed")
    breakup_chunk(chunk, validate_crc=True)


def _summary_problem(path: Path, footer: Footer, size: int) -> str | None:
    if footer.summary_start == 0:
        return "it has no summary (it was not finished)"
    if footer.summary_crc == 0:
        return None
    end = size - _MAGIC_BYTES - _CRC_BYTES
    if not 0 < footer.summary_start < end:
        return "its footer points outside the file"
    with open(path, "rb") as f:
        f.seek(footer.summary_start)
        crc = zlib.crc32(f.read(end - footer.summary_start))
    if crc != footer.summary_crc:
        return f"its summary CRC fails (recorded {footer.summary_crc:#010x}, computed {crc:#010x})"
    return None


@dataclass(frozen=True)
class AttemptState:
    """One attempt's file and its state; a crashed one names its recovered copy, if any."""

    attempt: TrialAttempt
    state: str
    check: FileCheck | None = None  # of the finished file (None for a .partial)
    recovered: FileCheck | None = None  # of a crashed attempt's recovered copy
    superseded_by: str = ""

    @property
    def path(self) -> Path:
        return self.attempt.path

    @property
    def problem(self) -> str:
        return self.check.problem if self.check is not None and self.check.problem else ""


@dataclass
class TrialCheck:
    """Every file of one trial, oldest first, and the state of its newest attempt."""

    index: int
    attempts: list[AttemptState]

    @property
    def state(self) -> str | None:
        """The newest attempt's state; None when the trial was never recorded."""
        newest = self.newest
        return newest.state if newest is not None else None

    @property
    def newest(self) -> AttemptState | None:
        return max(self.attempts, key=lambda a: a.attempt.attempt, default=None)

    @property
    def good(self) -> bool:
        return self.state == GOOD


@dataclass
class SessionCheck:
    """Each planned trial of a session, checked."""

    trials: list[TrialCheck]

    def trial(self, index: int) -> TrialCheck:
        return next(t for t in self.trials if t.index == index)

    @property
    def all_good(self) -> bool:
        return all(t.good for t in self.trials)

    def corrupt(self) -> list[AttemptState]:
        return [a for t in self.trials for a in t.attempts if a.state == CORRUPT]


def journal_hashes(session: "Session") -> dict[str, str]:
    """File name -> the sha256 the journal last recorded for it (finished or recovered)."""
    out: dict[str, str] = {}
    for entry in session.journal.entries():
        name, sha = entry.get("file"), entry.get("sha256")
        kind = entry.get("kind")
        if kind in ("trial_finished", "trial_aborted", "trial_recovered") and name and sha:
            out[name] = sha
    return out


def check_trial_file(session: "Session", path: Path) -> FileCheck:
    """One file of `session`, checked against the journal's sha256 for it."""
    return check_file(path, journal_hashes(session).get(Path(path).name))


def verified(session: "Session", path: Path) -> FileCheck:
    """`check_trial_file`, raising CorruptTrialError when the file is not intact."""
    return check_trial_file(session, path).raise_if_corrupt()


def check_session(session: "Session") -> SessionCheck:
    """Check every file of every planned trial (and any trial found beyond the plan)."""
    hashes = journal_hashes(session)
    by_trial: dict[int, list[TrialAttempt]] = {}
    for a in session.attempts():
        by_trial.setdefault(a.index, []).append(a)
    indices = sorted(set(range(1, session.record.n + 1)) | set(by_trial))
    return SessionCheck([_check_trial(i, by_trial.get(i, []), hashes) for i in indices])


def _check_trial(index: int, files: list[TrialAttempt], hashes: dict[str, str]) -> TrialCheck:
    finished = [a for a in files if a.state == "finished"]
    partials = {a.attempt: a for a in files if a.state == "partial"}
    recovered = {a.attempt: a for a in files if a.state == "recovered"}
    newest = max((a.attempt for a in files), default=0)
    out = []
    for a in finished:
        check = check_file(a.path, hashes.get(a.path.name))
        if not check.intact:
            state = CORRUPT
        elif a.attempt < newest:
            state = SUPERSEDED
        elif check.outcome.get("status", "complete") != "complete":
            state = ABORTED
        elif check.outcome.get("qa") == "fail":
            state = FAILED_QA
        else:
            state = GOOD
        later = [b.path.name for b in files if b.attempt > a.attempt]
        out.append(AttemptState(a, state, check, superseded_by=later[-1] if later else ""))
    for number in sorted(set(partials) | set(recovered)):
        if number in {a.attempt for a in finished}:
            continue  # a finished file of the same attempt wins (the rename happened)
        attempt = partials.get(number) or recovered[number]
        copy = recovered.get(number)
        copy_check = check_file(copy.path, hashes.get(copy.path.name)) if copy else None
        out.append(AttemptState(attempt, CRASHED, recovered=copy_check))
    out.sort(key=lambda s: s.attempt.attempt)
    return TrialCheck(index, out)


def last_recorded_ns(session: "Session") -> int:
    """The latest log time of any message in any trial file of `session` (0: none).

    Read from each finished or recovered file's summary; a crashed `.partial` is scanned
    up to its torn tail. A file too damaged to say is passed over: what it held is lost.
    """
    from acquisition.reader import open_trial

    latest = 0
    for a in session.attempts():
        try:
            if a.state == "partial":
                latest = max(latest, _scan_last_ns(a.path))
                continue
            stats = open_trial(a.path).statistics
        except (OSError, RecordingError):
            continue
        if stats is not None and stats.message_count:
            latest = max(latest, stats.message_end_time)
    return latest


def _scan_last_ns(path: Path) -> int:
    from mcap.records import Message

    latest = 0
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Message):
                    latest = max(latest, record.log_time)
        except Exception:  # noqa: BLE001, S110 - the torn tail: everything before it counted
            pass
    return latest


class _HashingReader:
    """A read-only file that hashes what is read through it, and counts it."""

    def __init__(self, f) -> None:
        self._f = f
        self._sha = hashlib.sha256()
        self.count = 0

    def read(self, n: int = -1) -> bytes:
        data = self._f.read(n)
        self._sha.update(data)
        self.count += len(data)
        return data

    def drain(self) -> int:
        """Hash the rest of the file; the number of bytes that were left."""
        left = 0
        for block in iter(lambda: self._f.read(1 << 20), b""):
            self._sha.update(block)
            left += len(block)
        return left

    def hexdigest(self) -> str:
        return self._sha.hexdigest()

    # what StreamReader's ReadDataStream may ask of a stream
    def seekable(self) -> bool:
        return False

    def readable(self) -> bool:
        return True


def file_sha256(path: Path) -> str:
    """The sha256 of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _one_line(e: BaseException) -> str:
    text = str(e).strip().splitlines()
    return f"{type(e).__name__}: {text[0]}" if text and text[0] else type(e).__name__


__all__ = [
    "ABORTED",
    "CORRUPT",
    "CRASHED",
    "FAILED_QA",
    "GOOD",
    "STATES",
    "SUPERSEDED",
    "AttemptState",
    "CorruptTrialError",
    "FileCheck",
    "SessionCheck",
    "TrialCheck",
    "check_file",
    "check_session",
    "check_trial_file",
    "file_sha256",
    "journal_hashes",
    "last_recorded_ns",
    "verified",
]
