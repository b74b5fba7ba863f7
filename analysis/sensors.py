"""Sensor sets by name, mapped to a dataset's feature columns through its manifest.

A sensor set is written `imu+tension`; order and repeats do not matter (`tension+imu` is
the same set). Each sensor picks columns from the manifest's feature list by the fields
`rig dataset build` records (`source`, `field`, name):

- `imu`: every `/board` column of field `accel` or `gyro` (3 IMUs × 3 axes × 2 = 18);
  the random forest takes the FFT of these, the only periodic sensor.
- `ir`, `tension`, `tactile`: the `/board` column of that field.
- `camera_com`: `camera_com_x`, `camera_com_y`; `camera_pixels`: `camera_pixels`;
  `camera_regions`: `camera_region_0` …; `camera_pca`: `camera_pca_0` ….
"""

import re
from collections.abc import Iterable
from dataclasses import dataclass

from analysis.errors import UnknownSensorError

SENSORS = (
    "imu",
    "ir",
    "tension",
    "tactile",
    "camera_com",
    "camera_regions",
    "camera_pixels",
    "camera_pca",
)
PERIODIC = frozenset({"imu"})

_BOARD_FIELDS = {
    "imu": ("accel", "gyro"),
    "ir": ("ir",),
    "tension": ("tension",),
    "tactile": ("tactile",),
}
_CAMERA_NAMES = {
    "camera_com": re.compile(r"camera_com_[xy]$"),
    "camera_regions": re.compile(r"camera_region_\d+$"),
    "camera_pixels": re.compile(r"camera_pixels$"),
    "camera_pca": re.compile(r"camera_pca_\d+$"),
}
LABELS = {
    "imu": "IMU",
    "ir": "IR",
    "tension": "Tension",
    "tactile": "Tactile",
    "camera_com": "Camera",
    "camera_regions": "Regions",
    "camera_pixels": "Pixel",
    "camera_pca": "PCA",
}


@dataclass(frozen=True)
class SensorSet:
    """A set of sensors, kept in the canonical order of `SENSORS`."""

    names: tuple[str, ...]

    @property
    def key(self) -> str:
        """`imu+tension`: the set as the command line writes it."""
        return "+".join(self.names)

    @property
    def label(self) -> str:
        """`IMU/Tension`: the set as the paper's tables write it."""
        return "/".join(LABELS[n] for n in self.names)

    def __str__(self) -> str:
        return self.key


def sensor_set(spec: "str | Iterable[str] | SensorSet") -> SensorSet:
    """Parse `imu+tension` (or a list of names) into a `SensorSet`."""
    if isinstance(spec, SensorSet):
        return spec
    parts = spec.split("+") if isinstance(spec, str) else list(spec)
    names = {p.strip().lower() for p in parts if p.strip()}
    unknown = sorted(names - set(SENSORS))
    if unknown or not names:
        what = f"unknown sensor(s) {', '.join(unknown)}" if unknown else "no sensor given"
        raise UnknownSensorError(f"{what}; known sensors: {', '.join(SENSORS)} (join with +)")
    return SensorSet(tuple(n for n in SENSORS if n in names))


# The paper's twelve combinations, (a) to (l); "Camera" there is the centre of mass.
PAPER_COMBINATIONS = tuple(
    sensor_set(s)
    for s in (
        "imu+ir",
        "imu+ir+tension",
        "imu+ir+tactile",
        "imu+ir+tension+tactile",
        "imu+tension+tactile",
        "imu+tension",
        "imu+tactile",
        "imu+ir+camera_com",
        "imu+camera_com",
        "imu+tension+camera_com",
        "imu+ir+tension+tactile+camera_com",
        "imu+tension+tactile+camera_com",
    )
)
BASELINE = PAPER_COMBINATIONS[0]
SINGLE_SENSORS = tuple(sensor_set(s) for s in SENSORS)


def sensor_columns(features: list[dict], sensor: str) -> list[str]:
    """The manifest feature columns that make up one sensor, in manifest order."""
    if sensor in _BOARD_FIELDS:
        fields = _BOARD_FIELDS[sensor]
        return [
            f["name"]
            for f in features
            if f.get("source") == "/board" and f.get("field") in fields and f.get("feature", True)
        ]
    pattern = _CAMERA_NAMES[sensor]
    return [f["name"] for f in features if pattern.match(f["name"]) and f.get("feature", True)]


def columns(features: list[dict], sensors: SensorSet) -> tuple[list[str], list[str]]:
    """(periodic columns, other columns) of a sensor set; refuses a sensor with none."""
    periodic: list[str] = []
    other: list[str] = []
    for name in sensors.names:
        cols = sensor_columns(features, name)
        if not cols:
            raise UnknownSensorError(
                f"this dataset has no columns for sensor {name!r}; its features are "
                f"{', '.join(f['name'] for f in features)}"
            )
        (periodic if name in PERIODIC else other).extend(cols)
    return periodic, other
