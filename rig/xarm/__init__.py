"""The xArm6 backend over xarm-python-sdk (imported lazily, in `XArm.connect()`)."""

from rig.xarm.arm import XArm
from rig.xarm.errors import XArmError
from rig.xarm.output import XArmOutput

__all__ = ["XArm", "XArmError", "XArmOutput"]
