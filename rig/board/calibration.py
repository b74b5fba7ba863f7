"""Per-IMU bias in raw counts: measured at rest, stored in the rig file, removed by the driver.

The rig file's section looks like

    [calibration.imu]
    accel_bias_counts = [[ax, ay, az], [..], [..]]   # left finger, right finger, body
    gyro_bias_counts = [[gx, gy, gz], [..], [..]]

which is what `ImuCalibration.as_dict()` gives and `ImuCalibration.from_dict()` reads.
"""

import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from rig import units
from rig.board.protocol import FLAG_IMU_FAILED, SampleFrame
from rig.errors import ConfigError, RigError

# how long the IMUs are averaged at rest by default: long enough for a 0.1-count mean
CALIBRATION_SECONDS = 5.0

Triple = tuple[float, float, float]
ZERO: tuple[Triple, Triple, Triple] = ((0.0, 0.0, 0.0),) * 3
# A board at rest shows ≈2.7 counts of gyro noise; ten times that means it moved.
MAX_GYRO_STD_COUNTS = 30.0


class CalibrationError(RigError):
    """The board was not at rest, or too few frames arrived, to calibrate."""


@dataclass(frozen=True)
class ImuCalibration:
    """Bias of each IMU's accelerometer and gyro in raw counts, subtracted before scaling."""

    accel_bias_counts: tuple[Triple, Triple, Triple] = ZERO
    gyro_bias_counts: tuple[Triple, Triple, Triple] = ZERO
    details: dict = field(default_factory=dict, compare=False)

    @classmethod
    def from_dict(cls, data: Mapping | None) -> "ImuCalibration":
        """Read a rig file's `[calibration.imu]` table (or the output of `calibrate_imu`)."""
        if data is None:
            return cls()
        unknown = set(data) - {"accel_bias_counts", "gyro_bias_counts", "details"}
        if unknown:
            raise ConfigError(
                f"calibration.imu: unknown keys {sorted(unknown)}; "
                "use accel_bias_counts and gyro_bias_counts"
            )

        def triples(key: str) -> tuple[Triple, Triple, Triple]:
            rows = data.get(key, ZERO)
            if len(rows) != 3 or any(len(r) != 3 for r in rows):
                raise ConfigError(
                    f"calibration.imu.{key}: need 3 rows (one per IMU) of 3 counts, got {rows!r}"
                )
            first, second, third = (_triple(row) for row in rows)
            return first, second, third

        return cls(triples("accel_bias_counts"), triples("gyro_bias_counts"))

    def to_si(self, imu) -> tuple[list[list[float]], list[list[float]]]:
        """Raw counts [3][6] less the biases, as accel (m/s²) and gyro (rad/s) [3][3]."""
        accel = [
            [round(units.accel_counts_to_m_s2(row[j] - bias[j]), 5) for j in range(3)]
            for row, bias in zip(imu, self.accel_bias_counts, strict=True)
        ]
        gyro = [
            [round(units.gyro_counts_to_rad_s(row[3 + j] - bias[j]), 6) for j in range(3)]
            for row, bias in zip(imu, self.gyro_bias_counts, strict=True)
        ]
        return accel, gyro

    def as_dict(self) -> dict:
        """The rig file's `[calibration.imu]` table."""
        out: dict[str, Any] = {
            "accel_bias_counts": [list(r) for r in self.accel_bias_counts],
            "gyro_bias_counts": [list(r) for r in self.gyro_bias_counts],
        }
        if self.details:
            out["details"] = dict(self.details)
        return out


def _triple(row) -> Triple:
    x, y, z = row
    return float(x), float(y), float(z)


def calibrate_imu(board, seconds: float = CALIBRATION_SECONDS) -> dict:
    """Average the IMUs of a connected board at rest; return the `[calibration.imu]` table.

    The gyro bias is its mean; the accelerometer bias is its mean less 1 g on +z, so the
    board must lie still and level. Raises CalibrationError if it moved or frames were
    missing, and the board's own fault if it has one.
    """
    wanted = max(1, round(seconds * board.rate_hz))
    frames: list[SampleFrame] = []
    enough = threading.Event()

    def collect(frame: SampleFrame) -> None:
        if len(frames) < wanted:
            frames.append(frame)
        else:
            enough.set()

    unsubscribe = board.subscribe_frames(collect)
    try:
        deadline = time.monotonic() + 2 * seconds + 1.0
        while not enough.wait(0.05):
            board.check()
            if time.monotonic() > deadline:
                raise CalibrationError(
                    f"only {len(frames)} of {wanted} frames arrived in {2 * seconds + 1:.0f} s; "
                    "check the board (rig check) and retry"
                )
    finally:
        unsubscribe()
    one_g = units.ACCEL_LSB_PER_G
    accel: list[Triple] = []
    gyro: list[Triple] = []
    gyro_std: list[float] = []
    for i in range(3):
        rows = [f.imu[i] for f in frames if not f.flags & FLAG_IMU_FAILED[i]]
        if len(rows) < wanted // 2:
            raise CalibrationError(
                f"IMU {i} failed in {wanted - len(rows)} of {wanted} frames; check its wiring"
            )
        mean = [sum(r[j] for r in rows) / len(rows) for j in range(6)]
        std = [math.sqrt(sum((r[j] - mean[j]) ** 2 for r in rows) / len(rows)) for j in (3, 4, 5)]
        if max(std) > MAX_GYRO_STD_COUNTS:
            raise CalibrationError(
                f"IMU {i} moved during calibration (gyro std {max(std):.0f} counts); "
                "let the gripper hang still and retry"
            )
        accel.append((round(mean[0], 2), round(mean[1], 2), round(mean[2] - one_g, 2)))
        gyro.append((round(mean[3], 2), round(mean[4], 2), round(mean[5], 2)))
        gyro_std.append(round(max(std), 2))
    details = {"frames": len(frames), "seconds": seconds, "gyro_std_counts": gyro_std}
    return ImuCalibration(
        (accel[0], accel[1], accel[2]), (gyro[0], gyro[1], gyro[2]), details
    ).as_dict()
