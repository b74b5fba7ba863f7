"""session.json: what a session was started with, as a typed and versioned record.

It is written once, when the session folder is made, and never changed: the journal
says what happened afterwards. Everything a later `rig run --resume` needs to run the
same trials again is here (protocol, seed, the rig file, the whole schedule), and so is
everything a reader needs to trust the data (versions, the commit, the hardware).

Schema versions: 1 is this one. Records written before the suite versioned them carry
no `schema_version`; they are read as version 0 and brought up to 1 in memory (the file
is never rewritten).
"""

import json
import uuid
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from rig.errors import ConfigError

SCHEMA_VERSION = 1


class _Record(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PlannedTrial(_Record):
    """One trial of the schedule, as drawn and planned before trial 1."""

    index: int
    pull: dict[str, float] = Field(description="dx_mm, dy_mm, dz_mm, speed_mm_s, …")
    target: list[float] = Field(description="the pull's end pose: x, y, z (mm), roll, pitch, yaw")
    duration_s: float
    peak_speed_mm_s: float
    peak_acceleration_mm_s2: float
    planner: str
    specimen: dict[str, float | str] | None = Field(None, description="simulated rig only")
    mount: Literal["fixed_point", "magnet"] | None = Field(
        None, description="where the string is tied, for a protocol that draws it per trial"
    )
    grip_fraction: float | None = Field(
        None,
        description="the pressure regulator's setting, fraction of the working pressure, "
        "for a protocol that draws it per trial",
    )


class ProtocolOrigin(_Record):
    """Which installed package's protocol ran, and its version."""

    distribution: str
    version: str
    entry_point: str


def _new_uid() -> str:
    return str(uuid.uuid4())


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


class SessionRecord(_Record):
    """The start record of one session (`session.json`)."""

    schema_version: Literal[1] = 1  # SCHEMA_VERSION
    uid: str = Field(default_factory=_new_uid)
    protocol: str
    # None in sessions recorded before protocols came from entry points (the suite's own)
    protocol_origin: ProtocolOrigin | None = None
    created: str = Field(default_factory=_now, description="UTC, ISO 8601")
    seed: int
    n: int = Field(ge=1, description="trials planned")
    rig_source: str = Field(description="the rig file's path, or the built-in simulated rig")
    rig_text: str = Field(description="the rig file as it was read")
    rig: dict[str, Any] = Field(description="the rig file as validated, every default filled")
    simulated: bool
    realtime: bool = False
    schedule: list[PlannedTrial]
    versions: dict[str, str] = Field(default_factory=dict)
    git_commit: str = "unknown"
    hardware: str = "unknown"
    classifier: str = Field("", description="the online classifier (rig run --classifier)")

    def to_json(self) -> str:
        return self.model_dump_json(indent=2) + "\n"


def parse_record(text: str, where: Path | str) -> SessionRecord:
    """Read session.json text of any schema version; a ConfigError says what is wrong."""
    try:
        data = json.loads(text)
    except ValueError as e:
        raise ConfigError(f"{where} is not valid JSON ({e}); it is not a session record") from e
    if not isinstance(data, dict):
        raise ConfigError(f"{where} holds no session record (a JSON object)")
    version = data.get("schema_version", 0)
    if isinstance(version, int) and version > SCHEMA_VERSION:
        raise ConfigError(
            f"{where} is session schema {version}, newer than this suite reads "
            f"({SCHEMA_VERSION}): update the suite to open it"
        )
    if version == 0:
        data = _from_unversioned(data)
    try:
        return SessionRecord.model_validate(data)
    except ValidationError as e:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in err['loc']) or 'record'}: {err['msg']}"
            for err in e.errors()
        )
        raise ConfigError(
            f"{where} is not a session record this suite can read: {problems}"
        ) from None


def _from_unversioned(data: dict[str, Any]) -> dict[str, Any]:
    """A record from before schema versions: the same fields, without the version.

    Those sessions ran the first simulated world, before the realistic one became the
    default: a simulated rig without a `[sim] profile` is given `ideal`, so that it
    resumes with the specimens and signals it was recorded with.
    """
    data = {"schema_version": SCHEMA_VERSION, **data}
    rig = data.get("rig")
    if isinstance(rig, dict) and isinstance(rig.get("sim"), dict):
        data["rig"] = {**rig, "sim": {"profile": "ideal", **rig["sim"]}}
    return data
