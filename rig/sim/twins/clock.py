"""The session clock of the simulated rig: virtual time that advances the world."""

import time

from rig.sim.physics.world import SimWorld

PACING_CHUNK_NS = 10_000_000


class SimClock:
    """Virtual nanoseconds; `sleep_until` integrates the world up to that time.

    Headless runs go as fast as the CPU allows. With `realtime`, each 10 ms of virtual
    time waits for 10 ms of wall time, so a person can react to what they see.
    """

    def __init__(self, world: SimWorld, realtime: bool = False) -> None:
        self.world = world
        self.realtime = realtime
        self._wall_origin: float | None = None
        self._virtual_origin = 0

    @property
    def runs_by_itself(self) -> bool:
        """Paced to the wall clock, time passes; unpaced, it holds still between sleeps."""
        return self.realtime

    def now_ns(self) -> int:
        return self.world.t_ns

    def sleep_until(self, t_ns: int) -> None:
        if not self.realtime:
            self.world.advance_to(t_ns)
            return
        if self._wall_origin is None:
            self._wall_origin, self._virtual_origin = time.monotonic(), self.world.t_ns
        while self.world.t_ns < t_ns:
            self.world.advance_to(min(t_ns, self.world.t_ns + PACING_CHUNK_NS))
            due = self._wall_origin + (self.world.t_ns - self._virtual_origin) / 1e9
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
