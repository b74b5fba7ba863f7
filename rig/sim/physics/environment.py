"""The lab around the rig, per session: air and board temperature, ambient infrared, light.

The board warms from the room's temperature after power-up, with a time constant of
tens of minutes; the lab light's infrared drifts over minutes (daylight, other lamps).
Each is drawn from the session seed, so two sessions of one rig differ as two days in a
lab do, while the rig's own parts stay the same.
"""

import math

import numpy as np

from rig.config_sim import SimWorldConfig


class Environment:
    """Slow quantities of one session, as functions of the session clock."""

    def __init__(self, cfg: SimWorldConfig, rng: np.random.Generator) -> None:
        e, c, ir = cfg.environment, cfg.camera, cfg.ir

        def u(r):
            return float(rng.uniform(r[0], r[1]))

        self.ambient_c = u(e.ambient_c)
        self.warmup_c = u(e.board_warmup_c)
        self.warmup_tau_s = u(e.warmup_time_constant_s)
        self.ambient_ir_ma = u(ir.ambient_ma)
        self.ir_drift = ir.ambient_drift
        self.ir_periods = [u((60.0, 180.0)), u((200.0, 600.0))]
        self.ir_phases = [u((0.0, 2 * math.pi)), u((0.0, 2 * math.pi))]
        self.light_level = u(c.light_level)
        self.colour_temperature_k = u(c.colour_temperature_k)
        self.light_direction = u((-0.6, 0.6))

    def board_temperature_c(self, t_s: float) -> float:
        return self.ambient_c + self.warmup_c * (1.0 - math.exp(-t_s / self.warmup_tau_s))

    def ambient_ir(self, t_s: float) -> float:
        """The lab light's infrared at the IR sensor (mA of photocurrent)."""
        wobble = sum(
            math.sin(2 * math.pi * t_s / p + ph)
            for p, ph in zip(self.ir_periods, self.ir_phases, strict=True)
        )
        return self.ambient_ir_ma * (1.0 + 0.5 * self.ir_drift * wobble)
