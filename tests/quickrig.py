"""A short-pull simulated rig for tests that run at the wall clock's pace, and test doubles."""

import threading
from importlib import resources

from protocols import SessionRun, start_session
from rig.config import RigFile, parse_rig

# the built-in simulated rig with a 40 mm pull at ~25 mm/s: a trial takes about 3 s
QUICK_TEXT = (
    resources.files("rig").joinpath("rigs/sim.toml").read_text()
    + """
[pull]
dx_mm = -40.0
speed_mm_s = [24.0, 25.0]

[trial]
close_s = 0.3
post_roll_s = 0.2
open_s = 0.1
"""
)


def quick_run(
    out, protocol="pick", n=1, seed=3, realtime=True, interactive=True, text=None, classifier=None
) -> SessionRun:
    """A session of the quick rig, ready to run; `interactive`: a person at the console."""
    text = text or QUICK_TEXT
    rig = RigFile(parse_rig(text, "quick test rig"), "quick test rig", text)
    return start_session(
        protocol,
        n,
        rig=rig,
        seed=seed,
        out=out,
        realtime=realtime,
        console=interactive,
        classifier=classifier,
    )


class FakeTimedOutput:
    """Wraps a digital output and notes the wall time of each release() command."""

    def __init__(self, inner, clock) -> None:
        self._inner = inner
        self._clock = clock
        self.released_at: list[int] = []
        self.event = threading.Event()

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def release(self) -> None:
        self._inner.release()
        self.released_at.append(self._clock())
        self.event.set()
