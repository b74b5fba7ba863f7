"""The few things we do with xarm-python-sdk itself: open it lazily, and check its return codes."""

import contextlib
import io
import logging
import socket
import sys
import threading
from collections.abc import Callable

from rig.xarm.errors import XArmError, controller_error, sdk_error

CONTROL_PORT = 502  # the controller's; a simulated one listens where root is not needed

# clean_error()/clean_warn() hand back the raw reply status: 1 or 2 while an error or a
# warning is still latched (an E-stop still pressed). The error check that follows the
# start-up sequence says which, with its own hint, so these two do not fail on their own.
LATCHED = (0, 1, 2)
# The SDK takes no control port: `connect()` reads the module-wide constant
# XCONF.SocketConf.TCP_CONTROL_PORT (xarm/x3/base.py; its second socket uses the port + 1).
# We set it for the length of one connect and put it back, under this lock, so that two
# arms connecting at once from two threads never open each other's port.
_CONTROL_PORT_LOCK = threading.Lock()


SDK_LOGGER = "rig.xarm.sdk"
_routed = False


def route_sdk_output() -> None:
    """Send everything the SDK prints or logs to the `rig.xarm.sdk` logger; import it.

    The SDK prints its version when imported, logs through handlers of its own on stdout
    (a hundred "xArm is not connected" lines when the arm is not there) and prints a
    line on connecting: all of it would land in a table or through a progress bar. Its
    handlers are replaced by one that hands each record to our logger, and its modules'
    `print` is pointed there too; the session's log file and `-v` decide where it goes.
    Idempotent; the first call imports the SDK.
    """
    global _routed
    if _routed:
        return
    target = logging.getLogger(SDK_LOGGER)
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        import xarm.wrapper  # noqa: F401 - its import prints the SDK version
        from xarm.core.utils import log
    for line in printed.getvalue().splitlines():
        target.info(line)

    class _Forward(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            target.handle(record)

    for sdk_logger in (log.Logger.logger, logging.getLogger("origin.print")):
        for handler in list(sdk_logger.handlers):
            sdk_logger.removeHandler(handler)
        sdk_logger.addHandler(_Forward())
        sdk_logger.propagate = False

    def _print(*args, sep=" ", end="\n", file=None, flush=False) -> None:
        if file not in (None, sys.stdout):
            print(*args, sep=sep, end=end, file=file, flush=flush)
        else:
            target.info(sep.join(map(str, args)))

    for name, module in list(sys.modules.items()):
        if name == "xarm" or name.startswith("xarm."):
            vars(module)["print"] = _print  # shadows the builtin for that module only
    _routed = True


def open_sdk(ip: str, control_port: int = CONTROL_PORT):
    """Connect an `XArmAPI` to `ip`; raise XArmError when the controller cannot be reached.

    The SDK is imported here and nowhere else: importing it prints its version and makes a
    log folder, and each of its sockets calls `socket.setdefaulttimeout(1)` for the whole
    process. We put the previous default back once it has connected, so no other socket
    of the suite inherits a one-second timeout (the SDK's own sockets set theirs
    explicitly; a report socket it reopens later sets the default again, which we cannot
    prevent without patching it).
    """
    route_sdk_output()
    from xarm.core.config.x_config import XCONF
    from xarm.wrapper import XArmAPI

    # forbid_uds: otherwise the SDK silently talks to /tmp/xarmcontroller_uds_502 whenever
    # that file exists, whatever ip was given. do_not_open, then connect(): when connecting
    # fails we still hold the object, and disconnect() closes the socket of the attempt.
    api = XArmAPI(ip, is_radian=False, forbid_uds=True, do_not_open=True)
    previous = socket.getdefaulttimeout()
    try:
        with _CONTROL_PORT_LOCK:
            sdk_port = XCONF.SocketConf.TCP_CONTROL_PORT
            XCONF.SocketConf.TCP_CONTROL_PORT = control_port
            try:
                api.connect()
            finally:
                XCONF.SocketConf.TCP_CONTROL_PORT = sdk_port
        return api
    except Exception as e:  # noqa: BLE001 - the SDK raises bare Exception on a failed connect
        api.disconnect()
        where = ip if control_port == CONTROL_PORT else f"{ip} port {control_port}"
        raise XArmError(
            -1,
            "sdk",
            f"cannot connect to the controller at {where}: {e}",
            hint=f"check that the control box is on and that `ping {ip}` answers, that the "
            "arm's IP in the rig file is right, and that no other program (xArm Studio) "
            "holds the arm",
        ) from e
    finally:
        socket.setdefaulttimeout(previous)


def sdk_version() -> str:
    route_sdk_output()
    from xarm.version import __version__

    return __version__


def call(action: str, fn: Callable[..., int], *args, ok: tuple[int, ...] = (0,), **kwargs) -> int:
    """Call an SDK function that returns a code; raise XArmError unless the code is in `ok`."""
    code = fn(*args, **kwargs)
    if code not in ok:
        raise sdk_error(code, action)
    return code


def raise_controller_error(api, action: str) -> tuple[int, int]:
    """Re-read the error register (the SDK's cache is 5 Hz); raise if it holds an error."""
    code, (error, warning) = api.get_err_warn_code()
    if code != 0:
        raise sdk_error(code, f"get_err_warn_code() {action}")
    if error:
        raise controller_error(error, action)
    return error, warning


def enable(api) -> None:
    """The start-up sequence: clear warnings and errors, enable, position mode, state 0."""
    call("clean_warn", api.clean_warn, ok=LATCHED)
    call("clean_error", api.clean_error, ok=LATCHED)
    call("motion_enable(True)", api.motion_enable, True)
    call("set_mode(0)", api.set_mode, 0)
    call("set_state(0)", api.set_state, 0)


def halt_reason(api) -> XArmError:
    """Why the controller stopped a line we did not stop (30003 carries no error codes)."""
    code, (error, _warning) = api.get_err_warn_code()
    if code != 0:
        return sdk_error(code, "get_err_warn_code() after the arm stopped")
    if error:
        return controller_error(error, "the controller stopped the motion")
    return XArmError(
        -9,
        "sdk",
        "the controller stopped the motion with no error code",
        hint="another client (xArm Studio, the pendant, a script) may have stopped it",
    )


def describe(api) -> dict[str, str]:
    """Firmware, serial numbers and SDK version of a connected `XArmAPI`."""
    major, minor, revision = api.version_number
    return {
        "firmware": f"{major}.{minor}.{revision}",
        "version_string": str(api.version),
        "robot_sn": str(api.sn),
        "control_box_sn": str(api.control_box_sn),
        "axis": str(api.axis),
        "sdk": sdk_version(),
    }
