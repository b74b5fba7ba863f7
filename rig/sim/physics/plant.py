"""A cherry tomato on its plant: the pedicel, its abscission joint and the swinging truss.

The pedicel joins the fruit's calyx to the truss. The truss is compliant and light: its
end is a damped mass on a spring about where it hung, so the pull drags it along and it
swings. The pedicel breaks at its abscission joint when its tension passes the fruit's
detachment force, which is lower when the pull is at an angle to the pedicel (Xie et
al. 2021, `rig.config_sim`). There is no magnet and no operator: separation is what the
forces do.
"""

import math

from rig.config_sim import PlantConfig
from rig.sim.physics.tomato import Tomato


class Truss:
    """The truss end the pedicel hangs from, and the pedicel's tension and strength."""

    def __init__(self, tomato: Tomato, cfg: PlantConfig, rest, calyx) -> None:
        self.rest = tuple(float(c) for c in rest)
        self.position = list(self.rest)
        self.velocity = [0.0, 0.0, 0.0]
        self.m_kg = tomato.truss_mass_g / 1000.0
        self.k = tomato.truss_stiffness_n_per_mm * 1000.0  # N/m
        self.c = 2.0 * tomato.truss_damping_ratio * math.sqrt(self.k * self.m_kg)
        self.k_pedicel = tomato.pedicel_stiffness_n_per_mm
        self.strength_n = tomato.abscission_force_n
        self.weakening = cfg.angle_weakening
        # the pedicel's own axis when the fruit hangs: from the truss towards the calyx
        d = [c - r for c, r in zip(calyx, self.rest, strict=True)]
        norm = math.sqrt(sum(v * v for v in d)) or 1.0
        self.axis = [v / norm for v in d]
        self.broken = False

    def pedicel_tension(self, extension_mm: float, rate_mm_s: float) -> float:
        """The pedicel as a stiff spring with a little damping, slack when short."""
        if self.broken or extension_mm <= 0:
            return 0.0
        return max(0.0, self.k_pedicel * extension_mm + 0.002 * rate_mm_s)

    def step(self, force_on_fruit, dt: float) -> None:
        """The truss end under the pedicel's pull (the reaction of `force_on_fruit`)."""
        for i in range(3):
            spring = -self.k * (self.position[i] - self.rest[i]) / 1000.0  # N
            damp = -self.c * self.velocity[i] / 1000.0
            a = (spring + damp - force_on_fruit[i]) / self.m_kg * 1000.0  # mm/s²
            self.velocity[i] += a * dt
            self.position[i] += self.velocity[i] * dt

    def breaks(self, tension_n: float, towards_truss) -> bool:
        """Whether the abscission joint gives way under `tension_n` in this direction."""
        if self.broken:
            return False
        # the pull's angle to the pedicel: the pedicel hangs from the truss towards the
        # calyx, the pull on the truss runs along `towards_truss` reversed
        cos = -sum(a * b for a, b in zip(self.axis, towards_truss, strict=True))
        sin = math.sqrt(max(0.0, 1.0 - min(1.0, cos * cos)))
        if tension_n >= self.strength_n * (1.0 - self.weakening * sin):
            self.broken = True
        return self.broken
