"""Where the suite's log goes: the session's log file, and the console with `-v`.

Everything logs under the `rig` logger (the xArm SDK's own output included, as
`rig.xarm.sdk`: `rig.xarm.sdk.route_sdk_output`). Nothing is printed unless asked: a
running session writes every record to its `session.log`, and `rig -v` also shows them
on the console, through rich, above a progress bar and never inside a table.
"""

import logging
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

SUITE_LOGGER = "rig"
LOG_FILE = "session.log"
_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


def quiet() -> None:
    """No record reaches stderr by Python's last resort when nobody listens."""
    suite = logging.getLogger(SUITE_LOGGER)
    suite.setLevel(logging.DEBUG)
    if not any(isinstance(h, logging.NullHandler) for h in suite.handlers):
        suite.addHandler(logging.NullHandler())


def show_on(console, level: int = logging.INFO) -> logging.Handler:
    """Show the suite's log records on a rich console (`-v`); returns the handler."""
    from rich.logging import RichHandler

    handler = RichHandler(console=console, show_path=False, markup=False, level=level)
    logging.getLogger(SUITE_LOGGER).addHandler(handler)
    quiet()
    return handler


@contextmanager
def log_file(folder: Path) -> Iterator[Path]:
    """Append every record of the suite to `folder/session.log` for the block."""
    path = Path(folder) / LOG_FILE
    handler = logging.FileHandler(path, encoding="utf-8", delay=True)
    handler.setFormatter(logging.Formatter(_FORMAT))
    handler.setLevel(logging.DEBUG)
    suite = logging.getLogger(SUITE_LOGGER)
    quiet()
    suite.addHandler(handler)
    try:
        yield path
    finally:
        suite.removeHandler(handler)
        handler.close()
