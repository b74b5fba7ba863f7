"""The ASCII lines of a serial load-cell amplifier: one reading per line, with or without a unit.

Accepted: `  1.234 N`, `+0001.234`, `-12.5kg`, `1.2e-3 kN`. Refused (counted as malformed):
empty values, overload marks such as `OL` or `-----`, two numbers, stray bytes.
"""

import re

_READING = re.compile(
    r"^\s*(?P<value>[+-]?\s*(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(?P<unit>[A-Za-z]+)?\s*$"
)
MAX_LINE_BYTES = 128


def parse_reading(line: bytes) -> tuple[float, str | None] | None:
    """The value and unit of one line (without its newline), or None if it is not a reading."""
    try:
        text = line.decode("ascii")
    except UnicodeDecodeError:
        return None
    match = _READING.match(text)
    if match is None:
        return None
    return float(match["value"].replace(" ", "")), match["unit"]


class LineSplitter:
    """Cuts a byte stream into lines; a line longer than MAX_LINE_BYTES is cut off and refused."""

    def __init__(self, skip_first_partial: bool = True) -> None:
        self._buffer = bytearray()
        # bytes before the first newline after opening may be the tail of a line
        self._synced = not skip_first_partial

    def feed(self, data: bytes) -> tuple[list[tuple[bytes, int]], int]:
        """Complete lines in `data` with their end offset in it, and the count of overlong ones."""
        lines, overlong = [], 0
        start = 0
        for i in _newlines(data):
            self._buffer += data[start:i]
            start = i + 1
            line = bytes(self._buffer).rstrip(b"\r")
            self._buffer.clear()
            if not self._synced:
                self._synced = True
                continue
            if line.strip():
                lines.append((line, i + 1))
        self._buffer += data[start:]
        if len(self._buffer) > MAX_LINE_BYTES:
            self._buffer.clear()
            self._synced = False  # the rest of that line, up to its newline, goes too
            overlong += 1
        return lines, overlong


def _newlines(data: bytes):
    i = data.find(b"\n")
    while i >= 0:
        yield i
        i = data.find(b"\n", i + 1)
