"""Rebuild an indexed trial file from a `.partial` left by a crash.

A crashed file has no summary, so the seeking reader refuses it; its data section is
append-only, so a linear scan recovers every complete chunk (everything up to the last
flush). The records are re-emitted into a new file; the partial is kept untouched.
"""

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import Writer

from acquisition.session import parse_trial_name
from rig.errors import RecordingError

if TYPE_CHECKING:
    from acquisition.session import Session

LIBRARY = "rig-suite/0.1 recovery"


def recover_partial(partial: Path, out: Path | None = None) -> tuple[Path, int]:
    """Write `trial-NNNN.recovered.mcap` beside `partial`; return it and the message count."""
    partial = Path(partial)
    if not partial.name.endswith(".mcap.partial"):
        raise RecordingError(f"{partial} is not a .mcap.partial file")
    out = out or recovered_name(partial)
    if out.exists():
        raise RecordingError(f"{out} already exists; recovered files are never overwritten")
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    count = 0
    tail = "none"
    with open(partial, "rb") as src, open(out, "xb") as dst:
        writer = Writer(dst)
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
        except Exception as e:  # the torn tail of the crashed file; everything before is kept
            tail = f"{type(e).__name__}: {e}"
        writer.add_metadata(
            "outcome", {"status": "crashed", "recovered_messages": str(count), "torn_tail": tail}
        )
        writer.finish()
    return out, count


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


def recover_trials(session: "Session") -> list[RecoveredTrial]:
    """Recover every partial of `session` not recovered yet; journal each as crashed.

    Nothing is overwritten or deleted: the partial stays as it was.
    """
    out = []
    for partial in session.partials():
        target = recovered_name(partial)
        if target.exists():
            out.append(RecoveredTrial(partial, target, None))
            continue
        recovered, count = recover_partial(partial, target)
        index, attempt, _ = parse_trial_name(partial.name) or (0, 0, "")
        session.journal.append(
            "trial_recovered",
            trial=index,
            attempt=attempt,
            partial=partial.name,
            file=recovered.name,
            messages=count,
            status="crashed",
        )
        out.append(RecoveredTrial(partial, recovered, count))
    return out
