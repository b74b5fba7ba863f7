"""The rig file: TOML read into pydantic models that reject unknown keys.

Each device section has a `kind` that chooses its backend (see `rig.factory`). Every
problem in a file is reported at once, with its key path and a hint.
"""

import difflib
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

from pydantic import (
    BaseModel,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic_core import ErrorDetails

from rig.config_section import Range, Section
from rig.config_sim import SimWorldConfig
from rig.errors import ConfigError
from trajectories import Pose, PullRanges, Workspace

BUILTIN_SIM_RIG = "built-in simulated rig"


# --- devices -------------------------------------------------------------------------


class SimArmConfig(Section):
    kind: Literal["sim"]


class XArmConfig(Section):
    kind: Literal["xarm"]
    ip: str = Field(description="controller address, e.g. 192.168.1.200")
    collision_sensitivity: int = Field(3, ge=0, le=5)
    tcp_load_kg: float = Field(0.35, ge=0)
    tcp_load_com_mm: tuple[float, float, float] = (0.0, 0.0, 40.0)
    # 30003 gives /arm/state at 100 Hz, 30000 at 250 Hz with controller timestamps
    report_port: Literal[30003, 30000] = 30003
    # the controller's is 502; a simulated controller listens where root is not needed. The
    # SDK also opens the port after it for one kind of request, hence at most 65534.
    control_port: int = Field(502, ge=1, le=65534, description="the controller's TCP port")


class SimBoardConfig(Section):
    kind: Literal["sim"]
    rate_hz: float = Field(150.0, gt=0)
    clock_drift_ppm: float = 2000.0


class ArduinoBoardConfig(Section):
    kind: Literal["arduino"]
    port: str = Field(description="/dev/serial/by-id/... is stable across replugs")
    baud: int = 500_000
    rate_hz: float = Field(150.0, gt=0)
    # no valid frame for this long is a stall: the trial is aborted and the arm stopped
    stall_timeout_s: float = Field(0.1, gt=0)


class SimLoadCellConfig(Section):
    kind: Literal["sim"]
    rate_hz: float = Field(150.0, gt=0)
    noise_n: float = Field(0.02, ge=0)


class BoardAdcLoadCellConfig(Section):
    kind: Literal["board_adc"]
    newtons_per_count: float
    tare_counts: int = 0


class SerialLoadCellConfig(Section):
    kind: Literal["serial_amplifier"]
    port: str
    baud: int = 115_200
    newtons_per_unit: float = 1.0
    rate_hz: float = Field(100.0, gt=0, description="the amplifier's output rate")
    stall_timeout_s: float = Field(0.5, gt=0)


class SimCameraConfig(Section):
    kind: Literal["sim"]
    width: int = Field(1280, ge=64)
    height: int = Field(720, ge=48)
    fps: float = Field(30.0, gt=0)
    jpeg_quality: int = Field(85, ge=10, le=100)


class OpenCVCameraConfig(Section):
    kind: Literal["opencv"]
    device: str = Field(description="/dev/video0, or a video file to replay")
    width: int = 1280
    height: int = 720
    fps: float = 30.0
    stall_timeout_s: float = Field(1.0, gt=0)
    loop: bool = Field(False, description="replay a video file from the start when it ends")


class SimOutputConfig(Section):
    kind: Literal["sim"]
    safe_state: Literal["engaged", "released"] = "released"


class XArmOutputConfig(Section):
    kind: Literal["xarm_controller_gpio", "xarm_tool_gpio"]
    pin: int = Field(ge=0, le=15, description="controller CO0-7 = 0-7, DO0-7 = 8-15; tool 0-4")
    active_high: bool = True
    safe_state: Literal["engaged", "released"] = "released"

    @model_validator(mode="after")
    def _tool_pins(self):
        if self.kind == "xarm_tool_gpio" and self.pin > 4:
            raise ValueError(f"the tool connector has outputs 0-4, not {self.pin}")
        return self


ArmConfig = Annotated[SimArmConfig | XArmConfig, Field(discriminator="kind")]
BoardConfig = Annotated[SimBoardConfig | ArduinoBoardConfig, Field(discriminator="kind")]
LoadCellConfig = Annotated[
    SimLoadCellConfig | BoardAdcLoadCellConfig | SerialLoadCellConfig, Field(discriminator="kind")
]
CameraConfig = Annotated[SimCameraConfig | OpenCVCameraConfig, Field(discriminator="kind")]
OutputConfig = Annotated[SimOutputConfig | XArmOutputConfig, Field(discriminator="kind")]


class SimPressureConfig(Section):
    """A simulated pressure regulator: it scales the grip force of the simulated world."""

    kind: Literal["sim"]
    max_fraction: float = Field(
        1.5, ge=1, le=3, description="highest setting, fraction of the working pressure"
    )
    safe_fraction: float = Field(1.0, ge=0, description="setting on every stop")


class XArmAnalogPressureConfig(Section):
    """A proportional regulator on an xArm control-box analogue output (AO0 or AO1)."""

    kind: Literal["xarm_controller_analog"]
    pin: int = Field(ge=0, le=1, description="analogue output AO0 = 0, AO1 = 1")
    volts_at_working: float = Field(
        gt=0, le=10, description="output voltage that sets the working pressure"
    )
    max_fraction: float = Field(1.5, ge=1, le=3)
    safe_fraction: float = Field(1.0, ge=0)

    @model_validator(mode="after")
    def _in_range(self):
        if self.volts_at_working * self.max_fraction > 10:
            raise ValueError("volts_at_working × max_fraction exceeds the output's 10 V")
        return self


PressureConfig = Annotated[
    SimPressureConfig | XArmAnalogPressureConfig, Field(discriminator="kind")
]


class OutputsConfig(Section):
    valve: OutputConfig = Field(description="gripper valve: engaged = fingers closed")
    magnet: OutputConfig = Field(description="release magnet: engaged = string held")
    pressure: PressureConfig | None = Field(
        None, description="the gripper's pressure regulator, where the rig has one"
    )


# --- motion and safety ---------------------------------------------------------------


class PoseConfig(Section):
    x: float
    y: float
    z: float
    roll: float = 180.0
    pitch: float = 0.0
    yaw: float = 0.0

    def to_pose(self) -> Pose:
        return Pose(self.x, self.y, self.z, self.roll, self.pitch, self.yaw)


class MotionConfig(Section):
    home: PoseConfig
    return_speed_mm_s: float = Field(60.0, gt=0)
    return_acceleration_mm_s2: float = Field(300.0, gt=0)


class WorkspaceConfig(Section):
    x_mm: Range
    y_mm: Range
    z_mm: Range
    max_speed_mm_s: float = Field(gt=0)
    max_acceleration_mm_s2: float = Field(gt=0)

    def to_workspace(self) -> Workspace:
        return Workspace(
            self.x_mm, self.y_mm, self.z_mm, self.max_speed_mm_s, self.max_acceleration_mm_s2
        )


class PullConfig(Section):
    dx_mm: float = -180.0
    dy_mm: Range = (-40.0, 40.0)
    dz_mm: Range = (-15.0, 15.0)
    speed_mm_s: Range = (15.0, 25.0)
    acceleration_mm_s2: float = Field(200.0, gt=0)

    @field_validator("speed_mm_s")
    @classmethod
    def _positive(cls, value):
        if value[0] <= 0:
            raise ValueError("speeds must be positive")
        return value

    def to_ranges(self) -> PullRanges:
        return PullRanges(
            self.dx_mm, self.dy_mm, self.dz_mm, self.speed_mm_s, self.acceleration_mm_s2
        )


class TrialTimingConfig(Section):
    close_s: float = Field(0.6, ge=0, description="valve on until the pull starts")
    post_roll_s: float = Field(0.5, ge=0, description="recording after the pull ends")
    open_s: float = Field(0.4, ge=0, description="valve off before the return")


class RecordingConfig(Section):
    # lz4 by default: camera JPEGs barely compress (zstd saved 4 % of a trial's bytes for
    # a third more recorder time, docs/benchmarks.md); the JSON sensor channels still shrink
    compression: Literal["zstd", "lz4", "none"] = "lz4"
    chunk_size: int = Field(1 << 20, ge=1024)
    fsync_interval_s: float = Field(1.0, gt=0)


class QaConfig(Section):
    """The quality gate at the end of each trial, and the watchdog while it records."""

    min_rate_fraction: float = Field(
        0.97, gt=0, le=1, description="achieved / nominal rate each stream must reach"
    )
    min_camera_fps_fraction: float = Field(
        0.9, gt=0, le=1, description="achieved / nominal camera frame rate"
    )
    max_sequence_gaps: int = Field(0, ge=0, description="sensor-board sequence gaps per trial")
    max_dropped: int = Field(0, ge=0, description="messages the recorder dropped per trial")
    stall_timeout_s: float = Field(
        1.0, gt=0, description="a stream silent this long while recording is a fault"
    )
    min_free_disk_mb: float = Field(
        200.0, ge=0, description="no trial starts with less free space than this"
    )


CorrectiveAction = Literal["pause", "slow", "back_off", "raise_grip"]


class CorrectionConfig(Section):
    """What a corrective plan (`pick-assist`) may do when the live grasp state says slip.

    On slip it takes `actions` in order, then goes on pulling; every motion still goes
    through the workspace and speed check. `raise_grip` needs `[outputs.pressure]`.
    """

    actions: tuple[CorrectiveAction, ...] = Field(
        ("back_off", "slow"), description="what to do on slip, in order"
    )
    back_off_mm: float = Field(3.0, gt=0, le=20, description="back along the pull, mm")
    pause_s: float = Field(0.3, ge=0, le=5, description="hold the arm still, s")
    slow_factor: float = Field(0.5, gt=0, le=1, description="pull speed after a slip / drawn")
    raise_grip_fraction: float = Field(
        1.3, gt=0, le=3, description="regulator setting on slip, fraction of working pressure"
    )
    max_corrections: int = Field(3, ge=0, description="slips acted on per trial")
    min_probability: float = Field(
        0.6, ge=0, le=1, description="act only on a decision at least this sure"
    )
    max_age_ms: float = Field(
        100.0, gt=0, description="act only on a decision about a sample this recent"
    )

    @model_validator(mode="after")
    def _once_each(self):
        if len(set(self.actions)) != len(self.actions):
            raise ValueError(f"each corrective action at most once, not {list(self.actions)}")
        return self


Triple = tuple[float, float, float]


class ImuCalibrationConfig(Section):
    """Per-IMU biases in raw counts (left finger, right finger, body), from `rig calibrate imu`."""

    accel_bias_counts: tuple[Triple, Triple, Triple] = ((0.0,) * 3,) * 3
    gyro_bias_counts: tuple[Triple, Triple, Triple] = ((0.0,) * 3,) * 3
    details: dict = {}


class CalibrationConfig(Section):
    imu: ImuCalibrationConfig = ImuCalibrationConfig()


class RigConfig(Section):
    """A whole rig: its devices, motion limits and trial timing."""

    name: str
    arm: ArmConfig
    board: BoardConfig
    loadcell: LoadCellConfig
    camera: CameraConfig
    outputs: OutputsConfig
    motion: MotionConfig
    workspace: WorkspaceConfig
    pull: PullConfig = PullConfig()
    trial: TrialTimingConfig = TrialTimingConfig()
    recording: RecordingConfig = RecordingConfig()
    sim: SimWorldConfig = SimWorldConfig()
    calibration: CalibrationConfig = CalibrationConfig()
    qa: QaConfig = QaConfig()
    correction: CorrectionConfig = CorrectionConfig()

    @property
    def is_simulated(self) -> bool:
        return all(
            d.kind == "sim"
            for d in (
                self.arm,
                self.board,
                self.loadcell,
                self.camera,
                self.outputs.valve,
                self.outputs.magnet,
                *([self.outputs.pressure] if self.outputs.pressure is not None else []),
            )
        )

    def simulated(self) -> "RigConfig":
        """This rig's motion, limits and timing with every device simulated."""
        return self.model_copy(
            update={
                "arm": SimArmConfig(kind="sim"),
                "board": SimBoardConfig(kind="sim", rate_hz=self.board.rate_hz),
                "loadcell": SimLoadCellConfig(kind="sim"),
                "camera": SimCameraConfig(kind="sim"),
                "outputs": OutputsConfig(
                    valve=SimOutputConfig(kind="sim", safe_state=self.outputs.valve.safe_state),
                    magnet=SimOutputConfig(kind="sim", safe_state=self.outputs.magnet.safe_state),
                    pressure=(
                        SimPressureConfig(
                            kind="sim",
                            max_fraction=self.outputs.pressure.max_fraction,
                            safe_fraction=self.outputs.pressure.safe_fraction,
                        )
                        if self.outputs.pressure is not None
                        else None
                    ),
                ),
            }
        )


@dataclass(frozen=True)
class RigFile:
    """A rig file: what it says, where it came from, and its text as read (for the record)."""

    config: RigConfig
    source: str
    text: str

    def simulated(self) -> "RigFile":
        """The same rig file with every device simulated (its motion and limits stay)."""
        return RigFile(self.config.simulated(), self.source, self.text)


def read_rig(path: str | Path | None) -> RigFile:
    """Read a rig file (None: the built-in simulated rig)."""
    if path is None:
        text = resources.files("rig").joinpath("rigs/sim.toml").read_text()
        return RigFile(parse_rig(text, BUILTIN_SIM_RIG), BUILTIN_SIM_RIG, text)
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ConfigError(f"cannot read rig file {path}: {e.strerror}") from e
    return RigFile(parse_rig(text, str(path)), str(path), text)


def load_rig(path: str | Path | None) -> tuple[RigConfig, str]:
    """Read a rig file (None: the built-in simulated rig); return it and where it came from."""
    rig = read_rig(path)
    return rig.config, rig.source


def parse_rig(text: str, source: str) -> RigConfig:
    """Validate rig-file text; a ConfigError lists every problem with its key path."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{source} is not valid TOML: {e}") from e
    try:
        return RigConfig.model_validate(data)
    except ValidationError as e:
        lines = [_describe(err, data) for err in e.errors()]
        raise ConfigError(
            f"{source} has {len(lines)} problem{'s' * (len(lines) != 1)}:\n  " + "\n  ".join(lines)
        ) from None


def _describe(err: ErrorDetails, data: dict) -> str:
    loc = _location(err)
    key = ".".join(loc) or "(top level)"
    if err["type"] == "extra_forbidden":
        return f"{key}: unknown key{_suggest(loc, data)}"
    if err["type"] == "missing":
        return f"{key}: missing; add it to the rig file (see rigs/lab.toml for an example)"
    if err["type"] == "union_tag_invalid":
        expected = err.get("ctx", {}).get("expected_tags", "")
        return f"{key}.kind: unknown kind {err['input'].get('kind')!r}; use one of {expected}"
    if err["type"] == "value_error":
        return f"{key}: {err['msg'].removeprefix('Value error, ')}"
    return f"{key}: {err['msg']} (got {err.get('input')!r})"


_UNION_FIELDS = {"arm", "board", "loadcell", "camera", "valve", "magnet"}


def _location(err: ErrorDetails) -> list[str]:
    """The key path of an error, without the discriminator values pydantic inserts."""
    loc = [str(p) for p in err["loc"]]
    if err["type"] == "union_tag_invalid":
        return loc
    # pydantic puts the chosen union member's tag ("sim", "xarm") after the section name
    return [p for i, p in enumerate(loc) if not (i > 0 and loc[i - 1] in _UNION_FIELDS)]


def _suggest(loc: list[str], data: dict) -> str:
    section_model = _model_at(loc[:-1], data)
    if section_model is None:
        return ""
    known = list(section_model.model_fields)
    close = difflib.get_close_matches(loc[-1], known, n=1)
    return f" (did you mean '{close[0]}'?)" if close else f"; known keys: {', '.join(known)}"


def _model_at(path: list[str], data: dict) -> type[BaseModel] | None:
    """The model class of the section at `path`, choosing a union member by its `kind`."""
    model: type[BaseModel] = RigConfig
    for part in path:
        field = model.model_fields.get(part)
        data = data.get(part, {}) if isinstance(data, dict) else {}
        if field is None:
            return None
        annotation = field.annotation
        candidates = [
            a
            for a in getattr(annotation, "__args__", (annotation,))
            if isinstance(a, type) and issubclass(a, BaseModel)
        ]
        kind = data.get("kind") if isinstance(data, dict) else None
        matching = [
            c
            for c in candidates
            if "kind" in c.model_fields
            and kind in getattr(c.model_fields["kind"].annotation, "__args__", ())
        ]
        candidates = matching or candidates
        if not candidates:
            return None
        model = candidates[0]
    return model
