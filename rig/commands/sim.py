"""`rig sim board` / `rig sim xarm`: start one wire-level simulator for a real driver."""

import argparse

from rich.console import Console

from rig.commandline import Command


def _arguments(sim: argparse.ArgumentParser) -> None:
    sim.add_argument("simulator", choices=["board", "xarm"])
    sim.add_argument("simulator_args", nargs=argparse.REMAINDER)


def _sim_command(args: argparse.Namespace, console: Console) -> int:
    from rig.factory import simulator_main

    return simulator_main(args.simulator)(args.simulator_args)


SIM = Command(
    name="sim",
    help="start a wire-level simulator for a real driver",
    description="board: the sensor board on a pty (prints the port); xarm: the fake xArm "
    "controller on 127.0.0.N. Options after the name go to the simulator (--help).",
    arguments=_arguments,
    run=_sim_command,
)
