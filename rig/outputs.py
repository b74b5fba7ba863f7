"""What the real digital outputs share: connect once, write only when connected, count writes."""

from rig.errors import NotConnectedError


class OutputDevice:
    """A `DigitalOutput`'s lifecycle: `engage()` / `release()` write through `_set(on)`.

    A subclass names itself (`name`), checks what it drives in `_open()`, writes the
    level in `_set()` and says what `engaged` is. An output stores no fault: a write
    that fails raises at once, in the caller's thread.
    """

    name: str = "digital output"

    def __init__(self) -> None:
        self._connected = False
        self._writes = 0

    def connect(self) -> None:
        """Check what the output is wired to; a second call does nothing."""
        if self._connected:
            return
        self._open()
        self._connected = True

    def close(self) -> None:
        self._connected = False

    def __enter__(self):
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def check(self) -> None:
        """Nothing to raise: an output keeps no fault of its own."""

    def stats(self) -> dict[str, int]:
        """Writes since the output was made (engage() twice writes twice)."""
        return {"writes": self._writes}

    def engage(self) -> None:
        self._write(True)

    def release(self) -> None:
        self._write(False)

    def _write(self, on: bool) -> None:
        if not self._connected:
            raise NotConnectedError(self.name)
        self._set(on)
        self._writes += 1

    def _open(self) -> None:
        raise NotImplementedError

    def _set(self, on: bool) -> None:
        raise NotImplementedError
