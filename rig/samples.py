"""What devices publish: a timestamped envelope around a typed payload.

Payloads are pydantic models so that the recorder can derive each channel's JSON Schema
from them (Foxglove then plots every field). Units are SI at this edge: m/s², rad/s, N,
mm and degrees for poses; ADC channels stay in raw counts.
"""

from dataclasses import dataclass
from typing import Literal

from pydantic import BaseModel, ConfigDict

GRASP_STATES = ("no_slip", "slip", "failed_grasp", "successful_pick")
GraspState = Literal["no_slip", "slip", "failed_grasp", "successful_pick"]


class _Payload(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class BoardReading(_Payload):
    """One 150 Hz cycle of the sensor board."""

    seq: int
    device_time_us: int
    accel: list[list[float]]
    gyro: list[list[float]]
    ir: int
    tension: int
    tactile: int
    flags: int = 0
    # raw count of a bridge ADC on the board, where the load cell is digitised there
    loadcell_counts: int | None = None


class ForceReading(_Payload):
    """The load cell's pulling force along the tool axis (tension positive)."""

    force_n: float


class ArmState(_Payload):
    """Measured and commanded TCP pose (mm, degrees) and the controller's state."""

    pose: list[float]
    commanded: list[float]
    state: str
    error_code: int = 0


class Event(_Payload):
    """A phase change, an operator action or a fault."""

    kind: str
    source: str = "runner"
    detail: dict[str, str | float | int | bool] = {}


class SimTruth(_Payload):
    """The simulator's true grasp state, for scoring labels and classifiers."""

    state: GraspState
    displacement_mm: float
    slip_speed_mm_s: float
    tension_n: float
    normal_force_n: float
    anchored: bool
    in_grasp: bool


class GraspStateReading(_Payload):
    """An online classifier's decision on one /board sample (`/grasp_state`).

    `state` is the class after the model's own majority filter, `probabilities` the
    model's class probabilities on this sample (in `classes` order), `sample_seq` and
    `sample_time_ns` the /board sample it decided on, `latency_ms` the wall time from
    that sample reaching the host to the decision, `model` what decided.
    """

    state: str
    raw_state: str
    probabilities: list[float]
    classes: list[str]
    sample_seq: int
    sample_time_ns: int
    latency_ms: float
    model: str = ""


@dataclass(frozen=True, slots=True)
class CameraFrame:
    """The camera's own JPEG bytes, never re-encoded."""

    jpeg: bytes
    width: int
    height: int
    frame_id: str = "gripper_camera"


Payload = (
    BoardReading | ForceReading | ArmState | Event | SimTruth | GraspStateReading | CameraFrame
)


@dataclass(frozen=True, slots=True)
class Sample:
    """A payload stamped on the session clock.

    `log_time_ns` is the best estimate of capture time; `publish_time_ns` is when the host
    received it.
    """

    topic: str
    log_time_ns: int
    publish_time_ns: int
    payload: Payload
