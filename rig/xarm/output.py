"""A digital output of the xArm controller or its tool flange: the valve or the magnet."""

from typing import Literal

from rig.errors import ConfigError, NotConnectedError
from rig.outputs import OutputDevice
from rig.xarm import sdk
from rig.xarm.arm import XArm

Kind = Literal["xarm_controller_gpio", "xarm_tool_gpio"]
_PINS = {"xarm_controller_gpio": range(16), "xarm_tool_gpio": range(5)}


class XArmOutput(OutputDevice):
    """One output pin, written through the XArm's own SDK connection.

    `xarm_controller_gpio` pins 0–7 are CO0–CO7 and 8–15 are DO0–DO7 on the control box;
    `xarm_tool_gpio` pins 0–4 are the tool flange's outputs. `engaged` is the state this
    process last commanded (False until the first engage() or release()): the runner sets
    both outputs explicitly at the start of every trial and in `Rig.safe_stop()`.
    """

    def __init__(
        self,
        arm: XArm,
        kind: Kind,
        pin: int,
        active_high: bool = True,
        name: str = "xArm digital output",
    ) -> None:
        if kind not in _PINS:
            raise ConfigError(f"{name}: kind must be one of {sorted(_PINS)}, not {kind!r}")
        if pin not in _PINS[kind]:
            pins = _PINS[kind]
            raise ConfigError(
                f"{name}: pin {pin} does not exist on {kind} (use {pins.start}–{pins.stop - 1})"
            )
        super().__init__()
        self.arm = arm
        self.kind = kind
        self.pin = pin
        self.active_high = active_high
        self.name = name
        self._engaged = False

    def _open(self) -> None:
        """Tell the controller to leave this output alone when the arm stops."""
        api = self._api()
        # Off on purpose. With reset-when-stop on, the controller drops these outputs on
        # every stop: a collision (C31), the E-stop path, and the set_state(4) our own
        # stop() sends on every abort. That would open the magnet and drop the tomato (its
        # safe state is "engaged"), and with active_high = false it would *energise* an
        # output instead. Rig.safe_stop() puts each output in its configured safe state
        # explicitly right after stopping the arm, so nothing is left to the controller.
        if self.kind == "xarm_controller_gpio":
            sdk.call("config_cgpio_reset_when_stop(False)", api.config_cgpio_reset_when_stop, False)
        else:
            sdk.call("config_tgpio_reset_when_stop(False)", api.config_tgpio_reset_when_stop, False)

    def describe(self) -> str:
        where = "control box" if self.kind == "xarm_controller_gpio" else "tool flange"
        pin = _pin_name(self.kind, self.pin)
        level = "high" if self.active_high else "low"
        return f"{pin} on the xArm's {where}, active {level}; the arm's stops leave it alone"

    @property
    def engaged(self) -> bool:
        return self._engaged

    def _set(self, engaged: bool) -> None:
        api = self._api()
        level = int(engaged == self.active_high)
        # sync=False: the default sync=True queues the change behind earlier moves, so the
        # valve would close (or the magnet release) only after the pull had finished
        if self.kind == "xarm_controller_gpio":
            action = f"set_cgpio_digital({self.pin}, {level}) for the {self.name}"
            sdk.call(action, api.set_cgpio_digital, self.pin, level, sync=False)
        else:
            action = f"set_tgpio_digital({self.pin}, {level}) for the {self.name}"
            sdk.call(action, api.set_tgpio_digital, self.pin, level, sync=False)
        self._engaged = engaged

    def _api(self):
        try:
            return self.arm.sdk
        except NotConnectedError:
            raise NotConnectedError(f"the xArm that the {self.name} is wired to") from None


def _pin_name(kind: Kind, pin: int) -> str:
    if kind == "xarm_tool_gpio":
        return f"TO{pin}"
    return f"CO{pin}" if pin < 8 else f"DO{pin - 8}"


class XArmAnalogOutput(OutputDevice):
    """A proportional pressure regulator on the control box's analogue output AO0 or AO1.

    The setting is a fraction of the working pressure: `volts_at_working` × fraction volts
    (0–10 V), written through the XArm's SDK connection (`set_cgpio_analog`).
    """

    def __init__(
        self,
        arm: XArm,
        pin: int,
        volts_at_working: float,
        max_fraction: float,
        safe_fraction: float = 1.0,
        name: str = "pressure regulator",
    ) -> None:
        if pin not in (0, 1):
            raise ConfigError(f"{name}: the control box has analogue outputs 0 and 1, not {pin}")
        super().__init__()
        self.arm, self.pin, self.name = arm, pin, name
        self.volts_at_working, self.max_fraction = volts_at_working, max_fraction
        self.safe_fraction = safe_fraction
        self._fraction = 0.0

    def _open(self) -> None:
        """Set the safe setting (the working pressure) as soon as the arm is connected."""
        self._connected = True
        try:
            self.set_fraction(self.safe_fraction)
        finally:
            self._connected = False

    def describe(self) -> str:
        return (
            f"AO{self.pin} on the xArm's control box, {self.volts_at_working:g} V = the working "
            "pressure"
        )

    @property
    def fraction(self) -> float:
        return self._fraction

    def set_fraction(self, fraction: float) -> None:
        if not 0.0 <= fraction <= self.max_fraction:
            raise ConfigError(
                f"the {self.name} goes from 0 to {self.max_fraction:g} of the working "
                f"pressure ([outputs.pressure] max_fraction), not {fraction:g}"
            )
        if not self._connected:
            raise NotConnectedError(self.name)
        volts = round(self.volts_at_working * fraction, 3)
        api = self._api()
        # sync=False: applied at once, not queued behind the pull (as the digital outputs)
        sdk.call(
            f"set_cgpio_analog({self.pin}, {volts}) for the {self.name}",
            api.set_cgpio_analog,
            self.pin,
            volts,
            sync=False,
        )
        self._fraction = fraction
        self._writes += 1

    def _set(self, on: bool) -> None:  # a regulator is set, not engaged
        self.set_fraction(1.0 if on else 0.0)

    def _api(self):
        try:
            return self.arm.sdk
        except NotConnectedError:
            raise NotConnectedError(f"the xArm that the {self.name} is wired to") from None
