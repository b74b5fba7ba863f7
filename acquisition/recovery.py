"""Rebuild an indexed trial file from a `.partial` left by a crash.

A crashed file has no summary, so the seeking reader refuses it; its data section is
append-only, so a linear scan recovers every complete chunk (everything up to the last
flush). The records are re-emitted into a new file; the partial is kept untouched.

Recovery cannot poison itself: the copy is written beside the partial under a temporary
name, fsynced, read back in full (`acquisition.integrity.check_file`) and only then
renamed to `trial-NNNN.recovered.mcap`. A recovered file counts only if it reads back; an
earlier one that does not (0 bytes, after a full disk) is set aside as
`….recovered.mcap.unreadable` — kept, never deleted — and the partial is recovered again.
"""

import errno
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import Writer

from acquisition.integrity import check_file
from acquisition.recorder import fsync_dir
from acquisition.session import parse_trial_name
from rig.errors import RecordingError
from rig.folders import read_only

if TYPE_CHECKING:
    from acquisition.session import Session

LIBRARY = "rig-suite/0.1 recovery"


def recover_partial(partial: Path, out: Path | None = None) -> tuple[Path, int]:
    """Write `trial-NNNN.recovered.mcap` beside `partial`; return it and the message count.

    The copy appears under its name only once it is complete and reads back; a full disk
    or any other failure leaves nothing behind but the untouched partial.
    """
    partial = Path(partial)
    if not partial.name.endswith(".mcap.partial"):
        raise RecordingError(f"{partial} is not a .mcap.partial file")
    out = out or recovered_name(partial)
    if out.exists():
        raise RecordingError(f"{out} already exists; recovered files are never overwritten")
    tmp = out.with_name(f"{out.name}.{os.getpid()}.tmp")
    try:
        count = _rebuild(partial, tmp)
        check = check_file(tmp)
        if not check.intact:
            raise RecordingError(f"the copy recovered from {partial.name} {check.problem}")
        os.link(tmp, out)  # never replaces a file that appeared meanwhile, unlike rename
    except OSError as e:
        raise _recovery_failed(partial, e) from None
    finally:
        tmp.unlink(missing_ok=True)
    fsync_dir(out.parent)
    return out, count


def _rebuild(partial: Path, out: Path) -> int:
    """Re-emit every complete record of `partial` into a new, finished file `out`."""
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    count = 0
    tail = "none"
    with open(partial, "rb") as src, open(out, "xb") as dst:
        writer = Writer(dst, enable_data_crcs=True)
        writer.start(profile="", library=LIBRARY)
        try:
            for record in StreamReader(src, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = writer.register_schema(
                        record.name, record.encoding, record.data
                    )
                elif isinstance(record, Channel):
                    channels[record.id] = writer.register_channel(
                        record.topic,
                        record.message_encoding,
                        schemas.get(record.schema_id, 0),
                        dict(record.metadata),
                    )
                elif isinstance(record, Message) and record.channel_id in channels:
                    writer.add_message(
                        channels[record.channel_id],
                        record.log_time,
                        record.data,
                        record.publish_time,
                        record.sequence,
                    )
                    count += 1
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, dict(record.metadata))
                elif isinstance(record, Attachment):
                    writer.add_attachment(
                        record.create_time,
                        record.log_time,
                        record.name,
                        record.media_type,
                        record.data,
                    )
        except OSError:
            raise  # reading the partial or writing the copy failed: nothing is recovered
        except Exception as e:  # noqa: BLE001 - the torn tail of the crashed file; all before it is kept
            tail = f"{type(e).__name__}: {e}"
        writer.add_metadata(
            "outcome", {"status": "crashed", "recovered_messages": str(count), "torn_tail": tail}
        )
        writer.finish()
        dst.flush()
        os.fsync(dst.fileno())
    return count


def _recovery_failed(partial: Path, e: OSError) -> RecordingError:
    if e.errno == errno.ENOSPC:
        need = partial.stat().st_size
        return RecordingError(
            f"no space left to recover {partial.name} in {partial.parent}: it needs about "
            f"{_mb(need)} MB free (the size of the partial); free some space and try again"
        )
    return RecordingError(f"cannot recover {partial.name}: {e.strerror or e}")


def space_needed(partials: list[Path]) -> int:
    """Bytes that recovering `partials` writes, at most (a copy is no larger than its partial)."""
    return sum(p.stat().st_size for p in partials)


def free_space(folder: Path) -> int:
    """Bytes free on the file system of `folder`."""
    return shutil.disk_usage(folder).free


def _mb(n: int) -> str:
    return f"{max(n, 1) / 1e6:.1f}" if n < 10e6 else f"{n / 1e6:.0f}"


@dataclass(frozen=True)
class RecoveredTrial:
    """One crashed trial's partial and the file recovered from it."""

    partial: Path
    recovered: Path
    messages: int | None  # None: recovered by an earlier run, left as it is

    @property
    def earlier(self) -> bool:
        return self.messages is None


def recovered_name(partial: Path) -> Path:
    """Where the file recovered from `partial` goes: `trial-NNNN[.rN].recovered.mcap`."""
    return partial.with_name(partial.name.removesuffix(".mcap.partial") + ".recovered.mcap")


def unreadable_name(recovered: Path) -> Path:
    """Where an unreadable recovered file is set aside: never over another one."""
    aside = recovered.with_name(recovered.name + ".unreadable")
    n = 2
    while aside.exists():
        aside = recovered.with_name(f"{recovered.name}.unreadable{n}")
        n += 1
    return aside


def to_recover(session: "Session") -> list[Path]:
    """The partials of `session` with no recovered copy that reads back."""
    out = []
    for partial in session.partials():
        target = recovered_name(partial)
        if not target.exists() or not check_file(target).intact:
            out.append(partial)
    return out


def recover_trials(session: "Session") -> list[RecoveredTrial]:
    """Recover every partial of `session` not recovered yet; journal each as crashed.

    Nothing is overwritten or deleted: the partial stays as it was, and a recovered copy
    that does not read back (a full disk, an older version) is set aside, renamed, before
    the partial is recovered again. Refuses, before writing anything, when the disk has
    too little space for the copies.
    """
    pending = set(to_recover(session))
    problem = read_only(session.path) if pending else None
    if problem:
        raise RecordingError(
            f"cannot recover {len(pending)} crashed trial(s) in {session.path}: {problem}"
        )
    need = space_needed(sorted(pending))
    if pending and free_space(session.path) < need:
        raise RecordingError(
            f"not enough space to recover {len(pending)} crashed trial(s) in {session.path}: "
            f"it needs about {_mb(need)} MB free, and {_mb(free_space(session.path))} MB "
            "are; free some space and try again"
        )
    out = []
    for partial in session.partials():
        target = recovered_name(partial)
        if partial not in pending:
            out.append(RecoveredTrial(partial, target, None))
            continue
        index, attempt, _ = parse_trial_name(partial.name) or (0, 0, "")
        if target.exists():
            problem = check_file(target).problem
            aside = unreadable_name(target)
            os.rename(target, aside)
            session.journal.append(
                "recovered_file_set_aside",
                trial=index,
                attempt=attempt,
                file=target.name,
                kept_as=aside.name,
                problem=problem,
            )
        recovered, count = recover_partial(partial, target)
        session.journal.append(
            "trial_recovered",
            trial=index,
            attempt=attempt,
            partial=partial.name,
            file=recovered.name,
            sha256=check_file(recovered).sha256,
            messages=count,
            status="crashed",
        )
        out.append(RecoveredTrial(partial, recovered, count))
    return out
