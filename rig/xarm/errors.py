"""xArm faults: the vendor's code kept, what it means, and what to do about it.

Two code spaces meet here and overlap (1 is "E-stop pressed" as a controller code but
"uncleared error" as an SDK return code), so every `XArmError` says which one it carries
in `source`: "controller" (the C-codes of the controller's error register, shown as
"C31" in xArm Studio) or "sdk" (the return codes of xarm-python-sdk calls).
"""

from typing import Literal

from rig.errors import DeviceError

Source = Literal["controller", "sdk"]

_CLEAR = (
    "then clear it (XArm.clear_fault(), with the operator's confirmation) before the next trial"
)
_SUPPORT = "power-cycle the control box; if it comes back, note the code and contact UFACTORY"

# code: (meaning, hint). Meanings follow the SDK's ControllerErrorCodeMap (1.18.4).
CONTROLLER_ERRORS: dict[int, tuple[str, str]] = {
    1: ("emergency stop button on the control box is pressed", f"release the E-stop, {_CLEAR}"),
    2: ("emergency IO of the control box is triggered", f"check the E-stop wiring, {_CLEAR}"),
    3: ("emergency stop of the three-state switch is pressed", f"release it, {_CLEAR}"),
    10: ("servo motor error", _SUPPORT),
    **{
        10 + j: (
            f"servo motor {j} error",
            f"check joint {j} for a hard stop or overload; {_SUPPORT}",
        )
        for j in range(1, 8)
    },
    18: ("force-torque sensor communication error", "check the sensor cable; " + _SUPPORT),
    19: ("end-effector communication error", "check the tool connector and its baud rate"),
    21: ("kinematic error", "the target is unreachable: check the pull ranges and the home pose"),
    22: ("self-collision error", "the target folds the arm onto itself: move the home pose"),
    23: ("joint angle exceeds its limit", "jog the joint back in range in xArm Studio, " + _CLEAR),
    24: ("speed exceeds limit", "lower the speed caps in [workspace] of the rig file"),
    25: ("planning error", "the line could not be planned: check the pose and orientation"),
    26: ("Linux RT error", _SUPPORT),
    27: ("command reply error", "another client may be commanding the arm: close xArm Studio"),
    28: ("end module communication error", "check the tool connector"),
    30: ("feedback speed exceeds limit", "lower the speed caps; check for a loose payload"),
    31: (
        "collision caused abnormal current",
        "check that nothing hit the arm; if the pull force tripped it, lower "
        "collision_sensitivity or set tcp_load_kg / tcp_load_com_mm to the real gripper "
        "in the rig file, " + _CLEAR,
    ),
    32: ("three-point circle calculation error", "not used by this rig: check for other clients"),
    33: ("controller GPIO error", "check the valve and magnet wiring on the control box"),
    34: ("recording timeout", "not used by this rig: check for other clients"),
    35: ("safety boundary limit", "the target is outside the controller's safety fence"),
    36: ("too many delay commands", "not used by this rig: check for other clients"),
    37: ("abnormal movement in manual mode", "leave manual (teach) mode in xArm Studio"),
    38: ("abnormal joint angle", _SUPPORT),
    39: ("power board master/slave IC communication error", _SUPPORT),
    40: ("no error-free joint trajectory found", "move the home pose away from singularities"),
    50: ("six-axis force-torque sensor read error", "check the sensor; " + _SUPPORT),
    53: ("six-axis force-torque sensor overloaded", "reduce the load on the sensor"),
    60: ("linear speed exceeded limit in servo_j mode", "lower the speed caps"),
    110: ("robot arm base board communication error", _SUPPORT),
    111: ("control box external RS-485 device communication error", "check RS-485 devices"),
}

_RECONNECT = (
    "check the Ethernet cable and the control box's power; the controller may still be "
    "finishing the last motion, so make sure the arm is still, then call XArm.reconnect() "
    "between trials with the operator's confirmation (the E-stop stays the primary safety)"
)

SDK_CODES: dict[int, tuple[str, str]] = {
    -1: ("not connected: the link to the controller is lost", _RECONNECT),
    -2: ("the arm is not enabled or not ready", "call XArm.clear_fault() to re-enable it"),
    -3: ("the SDK raised an exception for these parameters", "check the pose and speeds"),
    -4: ("command not supported by this firmware", "update the controller firmware"),
    -6: ("Cartesian limit reached", "the target is outside the controller's limits"),
    -7: ("joint limit reached", "the target needs a joint beyond its range: move the home pose"),
    -8: ("parameter out of range", "check the pose, speed and acceleration"),
    -9: ("the motion was stopped (state 4)", "someone or something stopped the arm: check it"),
    1: ("the controller has an uncleared error", "read the error code, " + _CLEAR),
    2: ("the controller has an uncleared warning", "read the warning, then clear it"),
    3: ("no reply from the controller in time", "the link may be lost: " + _RECONNECT),
    4: ("reply length error", "another client may share the port: close xArm Studio"),
    5: ("reply sequence number error", "another client may share the port: close xArm Studio"),
    6: ("reply protocol id error", "the SDK and firmware disagree: pin xarm-python-sdk==1.18.4"),
    7: ("reply function code mismatch", "another client may share the port: close xArm Studio"),
    8: ("could not send to the controller", _RECONNECT),
    9: (
        "the controller is not ready to move (stopped, mode changed or in error)",
        "call XArm.clear_fault() with the operator's confirmation",
    ),
    10: ("the controller rejected the command", "check the pose, mode and state"),
    100: ("the motion did not finish in time", "check the arm for a blockage; it was stopped"),
}


class XArmError(DeviceError):
    """An xArm fault; `code` is the vendor's code and `source` says whose code it is."""

    def __init__(
        self,
        code: int,
        source: Source,
        message: str = "",
        hint: str = "",
        *,
        action: str = "",
        device: str = "xArm",
    ) -> None:
        table = CONTROLLER_ERRORS if source == "controller" else SDK_CODES
        meaning, default_hint = table.get(code, (_unknown(code, source), _SUPPORT))
        text = message or meaning
        if source == "controller":
            text = f"C{code} {text}"
        if action:
            text = f"{action}: {text}"
        hint = hint or default_hint
        super().__init__(device, code, text, hint[:1].upper() + hint[1:])
        self.source = source
        self.meaning = meaning


def controller_error(code: int, action: str = "") -> XArmError:
    """The fault for a controller error code (the C-code xArm Studio shows)."""
    return XArmError(code, "controller", action=action)


def sdk_error(code: int, action: str) -> XArmError:
    """The fault for a non-zero SDK return code from `action` (e.g. "set_state(0)")."""
    return XArmError(code, "sdk", action=action)


def link_lost(detail: str) -> XArmError:
    """The link to the controller is gone; every SDK call now returns -1."""
    return XArmError(-1, "sdk", f"link to the controller lost ({detail})")


def _unknown(code: int, source: Source) -> str:
    if source == "controller":
        return "controller error (not in this table; see the xArm manual)"
    return f"SDK return code {code} (see xarm_api_code.md of xarm-python-sdk)"
