"""Read a trial back: metadata, decoded messages per topic, and per-topic statistics.

Every read checks MCAP's chunk CRCs, and a file that cannot be read raises a
RecordingError naming it (never a library's own exception); whether a file's bytes are
the ones the journal recorded is `acquisition.integrity`'s question.
"""

import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
from mcap.records import Statistics
from mcap.summary import Summary
from mcap_protobuf.decoder import DecoderFactory

from acquisition.channels import IMAGE_SCHEMA
from rig.errors import RecordingError


@dataclass(frozen=True)
class Message:
    topic: str
    log_time_ns: int
    publish_time_ns: int
    data: dict | bytes  # JSON as a dict; a camera frame as its JPEG bytes


class TrialFile:
    """A finished trial file, opened with the plain mcap reader."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        try:
            with open(self.path, "rb") as f:
                reader = make_reader(f, validate_crcs=True)
                summary = reader.get_summary()
                self.metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        except OSError as e:
            raise RecordingError(f"{self.path} cannot be opened ({e.strerror or e})") from e
        except Exception as e:  # noqa: BLE001 - a damaged file makes the library raise anything
            raise _unreadable(self.path, e) from e
        if summary is None:
            raise _unreadable(self.path, None)
        self.summary: Summary = summary

    @property
    def statistics(self) -> Statistics:
        """The summary's statistics record (our recorder always writes one)."""
        stats = self.summary.statistics
        if stats is None:
            raise _unreadable(self.path, None)
        return stats

    @property
    def topics(self) -> dict[str, int]:
        """Message count per topic."""
        counts = self.statistics.channel_message_counts
        return {ch.topic: counts.get(cid, 0) for cid, ch in self.summary.channels.items()}

    @property
    def schemas(self) -> dict[str, str]:
        return {
            ch.topic: self.summary.schemas[ch.schema_id].name
            for ch in self.summary.channels.values()
        }

    def channel_metadata(self, topic: str) -> dict[str, str]:
        for ch in self.summary.channels.values():
            if ch.topic == topic:
                return dict(ch.metadata)
        return {}

    def messages(self, *topics: str) -> Iterator[Message]:
        """Decoded messages in log-time order; RecordingError where the file is damaged."""
        with open(self.path, "rb") as f:
            reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
            messages = reader.iter_messages(topics=list(topics) or None)
            while True:
                try:
                    schema, channel, message = next(messages)
                    if schema is not None and schema.name == IMAGE_SCHEMA:
                        decoded = _decode_image(schema, message.data)
                    else:
                        decoded = json.loads(message.data)
                except StopIteration:
                    return
                except Exception as e:  # noqa: BLE001 - named, with the file, never passed over
                    raise _unreadable(self.path, e) from e
                yield Message(channel.topic, message.log_time, message.publish_time, decoded)


_image_decoder: Callable[[bytes], Any] | None = None


def _decode_image(schema, data: bytes) -> bytes:
    global _image_decoder
    decoder = _image_decoder
    if decoder is None:
        decoder = DecoderFactory().decoder_for("protobuf", schema)
        if decoder is None:
            raise RecordingError(f"the camera's schema {schema.name} has no protobuf decoder")
        _image_decoder = decoder
    return bytes(decoder(data).data)


def open_trial(path: Path) -> TrialFile:
    return TrialFile(path)


def topic_timing(path: Path) -> dict[str, tuple[int, int]]:
    """First and last log time per topic, without decoding any payload."""
    out: dict[str, tuple[int, int]] = {}
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            for _schema, channel, message in reader.iter_messages(log_time_order=False):
                first, last = out.get(channel.topic, (message.log_time, message.log_time))
                out[channel.topic] = (min(first, message.log_time), max(last, message.log_time))
    except OSError as e:
        raise RecordingError(f"{path} cannot be opened ({e.strerror or e})") from e
    except Exception as e:  # noqa: BLE001 - a damaged file makes the library raise anything
        raise _unreadable(Path(path), e) from e
    return out


def _unreadable(path: Path, error: BaseException | None) -> RecordingError:
    """The error for a file that cannot be read, with what to do about it."""
    if path.name.endswith(".partial"):
        what = "it was never finished (a crash): run `rig recover` to rebuild a readable copy"
    elif error is None:
        what = "it has no summary: it was not finished"
    else:
        text = str(error).strip().splitlines()
        what = f"it is damaged ({type(error).__name__}{': ' + text[0] if text else ''})"
    return RecordingError(f"{path} cannot be read: {what}")
