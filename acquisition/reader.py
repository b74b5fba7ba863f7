"""Read a trial back: metadata, decoded messages per topic, and per-topic statistics."""

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from mcap.reader import make_reader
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
                reader = make_reader(f)
                self.summary = reader.get_summary()
                self.metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        except Exception as e:
            raise RecordingError(
                f"{self.path} cannot be read ({e}); if it is a .partial, run `rig recover`"
            ) from e
        if self.summary is None:
            raise RecordingError(f"{self.path} has no summary: it was not finished")

    @property
    def topics(self) -> dict[str, int]:
        """Message count per topic."""
        counts = self.summary.statistics.channel_message_counts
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
        """Decoded messages in log-time order."""
        with open(self.path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for schema, channel, message in reader.iter_messages(topics=list(topics) or None):
                if schema is not None and schema.name == IMAGE_SCHEMA:
                    decoded = _decode_image(schema, message.data)
                else:
                    decoded = json.loads(message.data)
                yield Message(channel.topic, message.log_time, message.publish_time, decoded)


_image_decoder = None


def _decode_image(schema, data: bytes) -> bytes:
    global _image_decoder
    if _image_decoder is None:
        _image_decoder = DecoderFactory().decoder_for("protobuf", schema)
    return bytes(_image_decoder(data).data)


def open_trial(path: Path) -> TrialFile:
    return TrialFile(path)


def topic_timing(path: Path) -> dict[str, tuple[int, int]]:
    """First and last log time per topic, without decoding any payload."""
    out: dict[str, tuple[int, int]] = {}
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            first, last = out.get(channel.topic, (message.log_time, message.log_time))
            out[channel.topic] = (min(first, message.log_time), max(last, message.log_time))
    return out
