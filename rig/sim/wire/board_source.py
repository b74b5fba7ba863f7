"""Raw counts for the pty board, from the same physics as the simulated rig."""

from collections.abc import Callable

import numpy as np

from rig.config import RigConfig, load_rig
from rig.sim.physics.specimen import draw_specimens
from rig.sim.physics.world import SimWorld
from rig.sim.twins.board import SimSensorBoard
from rig.sim.twins.loadcell import NOISE_N, pulling_force_n

# imu [3][6] (ax, ay, az, gx, gy, gz), adc (IR, tension, tactile), load-cell count or None
RawCounts = tuple[tuple[tuple[int, ...], ...], tuple[int, int, int], int | None]
# a source gives the raw counts of the sample captured `t_ns` after the board first booted
Source = Callable[[int], RawCounts]

# the lab rig's bridge ADC scale (rigs/lab.toml: loadcell.newtons_per_count), and the
# in-process load cell's noise in its counts, so that both simulators read alike
NEWTONS_PER_COUNT = 0.0000119
LOADCELL_NOISE_COUNTS = NOISE_N / NEWTONS_PER_COUNT
SETTLE_NS = 2_000_000_000


class WorldSource:
    """A seated tomato held by the closed gripper at home: `SimSensorBoard.raw_counts`.

    The world is advanced to each sample's time as frames are produced, so the signals
    carry the rig's sensor models (biases, noise, FSR and IR curves); nothing moves
    unless a caller drives `world`.
    """

    def __init__(
        self,
        seed: int = 0,
        rate_hz: float = 150.0,
        loadcell: bool = False,
        config: RigConfig | None = None,
    ) -> None:
        if config is None:
            config, _ = load_rig(None)
        self.world = SimWorld(config, seed)
        self.board = SimSensorBoard(self.world, rate_hz)
        specimen = draw_specimens(np.random.default_rng([seed, 3]), config.sim, 1)[0]
        self.world.seat(specimen, on_magnet=False, trial_index=0)
        self.world.valve_on = True
        # the operator closed the gripper on the tomato a while ago: it hangs still
        self.world.advance_to(SETTLE_NS)
        self.loadcell = loadcell
        self._loadcell_rng = np.random.default_rng([seed, 11])

    def __call__(self, t_ns: int) -> RawCounts:
        if t_ns > self.world.t_ns:
            self.world.advance_to(t_ns)
        imu, adc = self.board.raw_counts(t_ns)
        count = None
        if self.loadcell:
            noise = self._loadcell_rng.normal(0.0, LOADCELL_NOISE_COUNTS)
            count = int(round(pulling_force_n(self.world) / NEWTONS_PER_COUNT + noise))
        return tuple(tuple(int(c) for c in row) for row in imu), adc, count
