"""The simulated operator: seats each tomato and fires the release when tension is high.

A person watches the string and presses release once its tension looks high; they act
after a human reaction delay, drawn per trial. The press goes through the same command
as the console's button. In the realistic world the person also watches the fruit, and
presses once they see it move in the fingers by a few millimetres (the fruit's position,
as an eye sees it, not the simulator's slip flag).
"""

from collections.abc import Callable

from rig.sim.physics.contact import FruitInGrasp
from rig.sim.physics.specimen import Specimen
from rig.sim.physics.world import SimWorld

WATCH_RATE_HZ = 50.0


class SimOperator:
    """Seats specimens in the world and presses release through `press_release`."""

    def __init__(self, world: SimWorld, specimens: list[Specimen]) -> None:
        self.world = world
        self.specimens = specimens
        self.press_release: Callable[[str], None] = lambda source: None
        self._press_at_ns: int | None = None
        self._pressed = False
        world.add_emitter(WATCH_RATE_HZ, self._watch)

    def seat(self, trial_index: int, on_magnet: bool) -> None:
        """Put trial `trial_index`'s tomato between the fingers (1-based)."""
        self.world.seat(self.specimens[trial_index - 1], on_magnet, trial_index)
        self._press_at_ns = None
        self._pressed = False
        self._start_mm: float | None = None

    def unseat(self) -> None:
        self.world.unseat()

    def _watch(self, t_ns: int) -> None:
        g = self.world.grasp
        if g is None or not g.on_magnet or self._pressed:
            return
        sp = g.specimen
        seen = g.tension_n >= sp.operator_threshold_n
        if isinstance(g, FruitInGrasp) and g.free_pos is None:  # the realistic world
            if self._start_mm is None and self.world.arm_moving:
                self._start_mm = g.contact_pos_mm
            if self._start_mm is not None:
                seen |= g.contact_pos_mm - self._start_mm >= g.specimen.operator_sees_slide_mm
        if self._press_at_ns is None and seen:
            self._press_at_ns = t_ns + int(sp.operator_delay_s * 1e9)
        if self._press_at_ns is not None and t_ns >= self._press_at_ns:
            self._pressed = True
            self.press_release("sim-operator")
