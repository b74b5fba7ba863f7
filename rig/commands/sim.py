"""`rig sim board` / `rig sim xarm`: start one wire-level simulator for a real driver."""

from rig.factory import simulator_main


def sim_command(args, console) -> int:
    return simulator_main(args.simulator)(args.simulator_args)
