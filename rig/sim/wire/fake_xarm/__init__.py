"""A loopback fake xArm controller for the real xarm-python-sdk: `FakeXArm`.

Run one from the command line with `python -m rig.sim.wire.fake_xarm --host 127.0.0.2`.
"""

from rig.sim.wire.fake_xarm.controller import GpioWrite, Move
from rig.sim.wire.fake_xarm.server import DEFAULT_VERSION, FakeXArm

__all__ = ["DEFAULT_VERSION", "FakeXArm", "GpioWrite", "Move"]
