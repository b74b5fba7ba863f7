"""`rig check`: connect to every device of a rig and say what was found, one row each."""

import argparse
import time
from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from rig.commandline import Command
from rig.errors import RigError

HINTS = {
    "arm": "is the controller on and reachable (ping its IP), is the E-stop released?",
    "valve": "the valve is wired to the arm controller's IO: check the arm first",
    "magnet": "the magnet is wired to the arm controller's IO: check the arm first",
    "board": "is the Arduino plugged in (ls /dev/serial/by-id), is another program using it?",
    "loadcell": "is the amplifier powered and on the port the rig file names?",
    "camera": "is the camera plugged in (v4l2-ctl --list-devices), is another program using it?",
    "pressure": "the pressure regulator is wired to the arm controller's analogue output: "
    "check the arm first, then its supply",
}
LISTEN_S = 1.0


def _arguments(check: argparse.ArgumentParser) -> None:
    check.add_argument("--rig", type=Path, help="rig file (default: the built-in simulated rig)")
    check.add_argument(
        "--wire-sim",
        action="store_true",
        help="run the real drivers against simulators on their real transports",
    )


def _check_command(args: argparse.Namespace, console: Console) -> int:
    from rig.config import load_rig
    from rig.factory import build_rig, wire_simulators

    config, source = load_rig(args.rig)
    if not args.wire_sim:
        console.print(f"rig: {source}", markup=False)
        return _check(build_rig(config, seed=0), config, console)
    console.print(
        "rig: every real driver against its simulator (--wire-sim), with "
        + (
            "the built-in simulated rig's limits" if args.rig is None else f"the limits of {source}"
        ),
        markup=False,
    )
    with wire_simulators(config, seed=0) as sims:
        wired = sims.rig_config()
        return _check(build_rig(wired, seed=0), wired, console)


def _check(rig, config, console: Console) -> int:
    table = Table(title=escape(f"rig check: {config.name}"))
    for col in ("device", "kind", "status", "found / what to do"):
        table.add_column(col, overflow="fold")
    kinds = {
        "arm": config.arm.kind,
        "valve": config.outputs.valve.kind,
        "magnet": config.outputs.magnet.kind,
        "board": config.board.kind,
        "loadcell": config.loadcell.kind,
        "camera": config.camera.kind,
    }
    if config.outputs.pressure is not None:
        kinds["pressure"] = config.outputs.pressure.kind
    failed = 0
    connected = []
    for name, device in rig.devices().items():
        try:
            device.connect()
            connected.append(device)
            table.add_row(name, kinds[name], "[green]ok[/]", escape(_describe(rig, name, device)))
        except (RigError, OSError) as e:
            failed += 1
            table.add_row(name, kinds[name], "[red]failed[/]", escape(f"{e}\n→ {HINTS[name]}"))
    problems = rig.close()
    console.print(table)
    for problem in problems:  # after the table, which says why a device did not answer
        console.print(f"[yellow]warning:[/] {escape(problem)}", soft_wrap=True)
    if failed:
        console.print(f"{failed} device{'s' * (failed != 1)} failed: fix them before `rig run`")
        return 1
    console.print("every device answered")
    return 0


def _describe(rig, name: str, device) -> str:
    found = device.describe()
    stream = next((s for s in rig.streams if s is device), None)
    if stream is not None:
        found += f"; {_measure_rate(rig, stream)}"
    return found


def _measure_rate(rig, stream) -> str:
    """Listen for a second and report the achieved rate and the last value."""
    times: list[int] = []
    last = []
    unsubscribe = stream.subscribe(
        lambda s: (times.append(s.log_time_ns), last[:1].clear(), last.append(s.payload))
    )
    end = rig.clock.now_ns() + int(LISTEN_S * 1e9)
    deadline = time.monotonic() + 5 * LISTEN_S
    while rig.clock.now_ns() < end and time.monotonic() < deadline:
        rig.clock.sleep_until(min(end, rig.clock.now_ns() + 10_000_000))
    unsubscribe()
    if len(times) < 2:
        return "no samples in 1 s"
    rate = (len(times) - 1) / ((times[-1] - times[0]) / 1e9)
    value = getattr(last[-1], "force_n", None) if last else None
    reading = f", reading {value:.3f} N" if value is not None else ""
    return f"{rate:.1f} Hz achieved (nominal {stream.rate_hz:g}){reading}"


CHECK = Command(
    name="check",
    help="preflight: connect to every device and report",
    description="Connect to every device of the rig file, print one row each, exit "
    "non-zero if any failed.",
    arguments=_arguments,
    run=_check_command,
)
