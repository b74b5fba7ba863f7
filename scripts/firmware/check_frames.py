"""Check what the real firmware sent under simavr against the Python wire format.

    check_frames.py UART.bin [--loadcell]

`scripts/check_firmware.sh` runs the built ELF for 2 simulated seconds with no I2C
devices attached and feeds it the host commands in `COMMANDS` below; every frame must
decode with `rig.board.protocol`, and the firmware must keep 150 Hz, flag its missing
IMUs, obey SET_OUTPUTS, count a damaged command, fall back to its safe outputs 500 ms
after the host went quiet, and answer a HELLO request. Exits 1 with a list of what
did not hold.
"""

import argparse
import sys

from rig.board import protocol as wire

SECONDS = 2.0
# (at ms of simulated time, bytes) fed to the sketch's UART0
COMMANDS = (
    (100, wire.encode(wire.pack_command(wire.SET_OUTPUTS, wire.OUTPUT_VALVE))),
    (300, bytes.fromhex("0510431f2e00")),  # SET_OUTPUTS whose argument byte was damaged
    (1200, wire.encode(wire.pack_command(wire.HELLO_REQUEST))),
)
ALL_IMUS_FAILED = sum(wire.FLAG_IMU_FAILED)


def check(data: bytes, loadcell: bool) -> list[str]:
    problems = []
    frames = []
    for chunk in wire.Deframer().feed(data):
        try:
            frames.append(wire.parse(wire.decode(chunk)))
        except wire.FrameError as e:
            problems.append(f"a frame did not decode: {e}")
    hellos = [f for f in frames if isinstance(f, wire.Hello)]
    samples = [f for f in frames if isinstance(f, wire.SampleFrame)]
    statuses = [f for f in frames if isinstance(f, wire.Status)]
    if not frames or not isinstance(frames[0], wire.Hello):
        return problems + ["the first frame is not a HELLO"]
    hello = frames[0]
    if hello.protocol != wire.PROTOCOL_VERSION:
        problems.append(f"HELLO says protocol {hello.protocol}, Python has {wire.PROTOCOL_VERSION}")
    if hello.has_loadcell != loadcell or not hello.features & wire.FEATURE_OUTPUTS:
        problems.append(f"HELLO features {hello.features:#x} do not match the build")
    if hello.safe_outputs != wire.DEFAULT_SAFE_OUTPUTS:
        problems.append(f"safe outputs {hello.safe_outputs:#x} differ from protocol.py's")
    if [f.seq for f in samples] != list(range(len(samples))):
        problems.append("sample seq is not 0, 1, 2, ... without gaps")
    if not 280 <= len(samples) <= 300:
        problems.append(f"{len(samples)} samples in {SECONDS} s is not 150 Hz")
    periods = [b.t_us - a.t_us for a, b in zip(samples, samples[1:], strict=False)]
    mean_us = sum(periods) / max(1, len(periods))
    if not 6660 <= mean_us <= 6673:
        problems.append(f"mean sample period {mean_us:.1f} µs, not 6666.5")
    for f in samples:
        if f.flags & ALL_IMUS_FAILED != ALL_IMUS_FAILED:
            problems.append(f"seq {f.seq}: IMUs not flagged failed with no I2C devices")
            break
        if f.flags & wire.FLAG_FRAME_SKIPPED:
            problems.append(f"seq {f.seq}: a skipped tick")
            break
        if (f.loadcell is not None) != loadcell:
            problems.append(f"seq {f.seq}: load-cell field present = {f.loadcell is not None}")
            break
        silent = bool(f.flags & wire.FLAG_HOST_SILENT)
        # the host spoke at 100 ms and went quiet: safe outputs from 600 ms on
        if (silent and f.t_us < 580_000) or (not silent and f.t_us > 620_000):
            problems.append(f"seq {f.seq} at {f.t_us} µs: host-silent flag {silent}")
            break
    if not statuses:
        problems.append("no STATUS frame")
    else:
        status = statuses[0]
        if status.imu_failures != (150, 150, 150):
            problems.append(f"STATUS counts IMU failures {status.imu_failures}, not 150 each")
        if (status.bad_commands, status.host_timeouts) != (1, 1):
            problems.append(
                f"STATUS: {status.bad_commands} bad commands and {status.host_timeouts} host "
                "timeouts, expected 1 and 1"
            )
        if status.outputs != wire.DEFAULT_SAFE_OUTPUTS:
            problems.append(f"STATUS outputs {status.outputs:#x} after the host went quiet")
    if len(hellos) != 2:
        problems.append(f"{len(hellos)} HELLOs: the HELLO request was not answered once")
    return problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("uart")
    parser.add_argument("--loadcell", action="store_true")
    parser.add_argument("--commands", action="store_true", help="print the simavr arguments")
    args = parser.parse_args()
    if args.commands:
        print(SECONDS, *(f"{at} {data.hex()}" for at, data in COMMANDS))
        return 0
    with open(args.uart, "rb") as f:
        problems = check(f.read(), args.loadcell)
    for problem in problems:
        print(f"firmware frames: {problem}", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
