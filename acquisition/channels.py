"""MCAP channels: JSON Schema from the payload models, foxglove.CompressedImage for frames."""

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pydantic import BaseModel

from rig.features import Feature
from rig.interfaces import Stream
from rig.samples import CameraFrame, Event

IMAGE_SCHEMA = "foxglove.CompressedImage"


@dataclass(frozen=True)
class ChannelSpec:
    """Everything the recorder needs to register one topic and encode its payloads."""

    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str
    # the payload's type is the topic's own (a CameraFrame, a dict of readings, ...)
    encode: Callable[[Any, int], bytes] = field(repr=False)
    metadata: dict[str, str] = field(default_factory=dict)
    queue_capacity: int = 4096


def json_channel(topic: str, model: type[BaseModel], features=(), rate_hz=None) -> ChannelSpec:
    """A channel whose messages are the model's JSON; Foxglove can plot every field."""
    schema = model.model_json_schema()
    schema.setdefault("title", model.__name__)
    serializer = model.__pydantic_serializer__
    metadata = {"features": json.dumps([f.as_dict() for f in features])}
    if rate_hz:
        metadata["rate_hz"] = f"{rate_hz:g}"
    return ChannelSpec(
        topic=topic,
        schema_name=f"rig.{model.__name__}",
        schema_encoding="jsonschema",
        schema_data=json.dumps(schema, sort_keys=True).encode(),
        message_encoding="json",
        encode=lambda payload, _t: serializer.to_json(payload, exclude_none=True),
        metadata=metadata,
    )


def image_channel(topic: str, features: tuple[Feature, ...], rate_hz=None) -> ChannelSpec:
    """`foxglove.CompressedImage` in protobuf: Foxglove shows it, the JPEG stays untouched."""
    from foxglove.messages import CompressedImage, Timestamp

    schema = CompressedImage.get_schema()

    def encode(frame: CameraFrame, log_time_ns: int) -> bytes:
        sec, nsec = divmod(log_time_ns, 1_000_000_000)
        return CompressedImage(
            timestamp=Timestamp(sec=sec, nsec=nsec),
            frame_id=frame.frame_id,
            data=frame.jpeg,
            format="jpeg",
        ).encode()

    metadata = {"features": json.dumps([f.as_dict() for f in features])}
    if rate_hz:
        metadata["rate_hz"] = f"{rate_hz:g}"
    return ChannelSpec(
        topic=topic,
        schema_name=schema.name,
        schema_encoding=schema.encoding,
        schema_data=bytes(schema.data),
        message_encoding="protobuf",
        encode=encode,
        metadata=metadata,
        queue_capacity=256,
    )


def channel_for_stream(stream: Stream) -> ChannelSpec:
    """The channel a streaming device declares through its topic, type and features."""
    if stream.message_type is CameraFrame:
        return image_channel(stream.topic, stream.features, stream.rate_hz)
    return json_channel(stream.topic, stream.message_type, stream.features, stream.rate_hz)


def events_channel() -> ChannelSpec:
    return json_channel("/events", Event)
