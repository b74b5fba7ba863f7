"""The one error hierarchy of the suite; every message says what to do next."""


class RigError(Exception):
    """Root of every error the suite raises on purpose."""


class ConfigError(RigError):
    """A rig file or a command-line option is wrong."""


class NotConnectedError(RigError):
    """A device was used before `connect()` or after `close()`."""

    def __init__(self, device: str) -> None:
        super().__init__(f"{device} is not connected; it must connect before it is used")
        self.device = device


class DeviceError(RigError):
    """A device reported a fault; `code` keeps the vendor's own error code."""

    def __init__(self, device: str, code: int, message: str, hint: str = "") -> None:
        text = f"{device}: error {code}: {message}"
        super().__init__(f"{text}. {hint}" if hint else text)
        self.device = device
        self.code = code
        self.hint = hint


class OutputExistsError(ConfigError):
    """A new output (a dataset, a model, a report) would go into a folder that is not empty."""


class DeviceFault(DeviceError):
    """A fault that one of the suite's own drivers defines: each subclass has its `code`
    and its `hint` (what to do), so a journal tells faults apart without parsing text.

    A raise may give a more specific hint than the class's. The xArm's faults carry the
    controller's own codes instead (`rig.xarm.errors.XArmError`).
    """

    code = 0
    hint = ""

    def __init__(self, device: str, message: str, hint: str | None = None) -> None:
        cls = type(self)
        super().__init__(device, cls.code, message, cls.hint if hint is None else hint)


class LimitError(RigError):
    """A motion would leave the workspace or exceed a speed or acceleration cap."""


class RecordingError(RigError):
    """Data could not be recorded, or a recording could not be read back."""
