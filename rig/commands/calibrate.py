"""`rig calibrate imu`: average the IMUs at rest and store the biases in the rig file."""

import argparse
import shutil
import tomllib
from datetime import UTC, datetime
from pathlib import Path

from rich.console import Console

from rig.commandline import Command
from rig.errors import ConfigError

SECTION = "[calibration.imu]"


def _arguments(calibrate: argparse.ArgumentParser) -> None:
    calibrate.add_argument("what", choices=["imu"], help="what to calibrate")
    calibrate.add_argument("--rig", type=Path, help="rig file with the real sensor board")
    from rig.board.calibration import CALIBRATION_SECONDS

    calibrate.add_argument(
        "--seconds",
        type=float,
        default=CALIBRATION_SECONDS,
        help=f"how long to average ({CALIBRATION_SECONDS:g} s)",
    )
    calibrate.add_argument(
        "--write",
        action="store_true",
        help="store the biases in the rig file's [calibration.imu] section",
    )
    calibrate.add_argument(
        "--wire-sim", action="store_true", help="calibrate the simulated board on its pty instead"
    )


def _calibrate_command(args: argparse.Namespace, console: Console) -> int:
    from rig.board import calibrate_imu
    from rig.config import load_rig
    from rig.factory import build_rig, wire_simulators

    config, source = load_rig(args.rig)
    if args.wire_sim:
        with wire_simulators(config, seed=0) as sims:
            rig = build_rig(sims.rig_config(), seed=0)
            table = _measure(rig, calibrate_imu, args.seconds)
    else:
        if config.board.kind != "arduino":
            raise ConfigError(
                f"{source} has no real sensor board to calibrate (board.kind = "
                f"{config.board.kind!r}); give --rig with an arduino board, or --wire-sim"
            )
        table = _measure(build_rig(config, seed=0), calibrate_imu, args.seconds)
    text = _toml(table)
    console.print(f"keep the gripper still and level; {args.seconds:g} s averaged:\n")
    console.print(text, markup=False, highlight=False, soft_wrap=True)
    if args.write:
        if args.rig is None:
            raise ConfigError("--write needs --rig FILE: the built-in rig file is not yours")
        backup = write_calibration(Path(args.rig), text)
        console.print(f"written into {args.rig} (the previous file is kept as {backup.name})")
    return 0


CALIBRATE = Command(
    name="calibrate",
    help="calibrate the sensor board's IMUs at rest",
    arguments=_arguments,
    run=_calibrate_command,
)


def _measure(rig, calibrate_imu, seconds: float) -> dict:
    rig.board.connect()
    try:
        return calibrate_imu(rig.board, seconds)
    finally:
        rig.board.close()


def _toml(table: dict) -> str:
    def rows(values) -> str:
        return (
            "[" + ", ".join("[" + ", ".join(f"{v:.2f}" for v in row) + "]" for row in values) + "]"
        )

    stamp = datetime.now(UTC).isoformat(timespec="seconds")
    return (
        f"{SECTION}\n# rig calibrate imu, {stamp}: left finger, right finger, body\n"
        f"accel_bias_counts = {rows(table['accel_bias_counts'])}\n"
        f"gyro_bias_counts = {rows(table['gyro_bias_counts'])}\n"
    )


def write_calibration(path: Path, section: str) -> Path:
    """Replace (or add) the rig file's [calibration.imu] section; keep the old file beside it."""
    text = path.read_text()
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    backup = path.with_name(f"{path.name}.{stamp}.bak")
    n = 1
    while backup.exists():  # never overwrite an earlier backup
        n += 1
        backup = path.with_name(f"{path.name}.{stamp}-{n}.bak")
    shutil.copy2(path, backup)
    lines = text.splitlines(keepends=True)
    out, skipping = [], False
    for line in lines:
        stripped = line.strip()
        if stripped == SECTION:
            skipping = True
            continue
        if skipping and stripped.startswith("["):
            skipping = False
        if not skipping:
            out.append(line)
    body = "".join(out).rstrip("\n") + "\n\n" + section
    tomllib.loads(body)  # never write a rig file that no longer parses
    path.write_text(body)
    return backup
