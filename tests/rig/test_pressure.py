"""The simulated pressure regulator: its setting is the grip's pressure in the world."""

import numpy as np
import pytest

from rig.config import read_rig
from rig.errors import ConfigError
from rig.factory import build_rig, draw_specimens


def _rig(profile: str):
    config = read_rig(None).config
    config = config.model_copy(update={"sim": config.sim.model_copy(update={"profile": profile})})
    specimens = draw_specimens(config, np.random.default_rng(5), 1)
    return build_rig(config, 5, specimens)


@pytest.mark.parametrize("profile", ["ideal", "realistic"])
def test_raising_the_regulator_raises_the_grip_force_and_a_stop_sets_it_back(profile):
    rig = _rig(profile)
    assert rig.pressure is not None and "pressure" in rig.devices()
    with rig:
        rig.person.seat(1, True)
        rig.valve.engage()
        rig.clock.sleep_until(rig.clock.now_ns() + 1_000_000_000)
        world = rig.arm.world
        working = world.grasp.normal_n
        rig.pressure.set_fraction(1.4)
        rig.clock.sleep_until(rig.clock.now_ns() + 1_000_000_000)
        assert world.grasp.normal_n > 1.3 * working > 0
        with pytest.raises(ConfigError, match="max_fraction"):
            rig.pressure.set_fraction(2.0)
        assert rig.safe_stop() == []
        assert rig.pressure.fraction == 1.0
