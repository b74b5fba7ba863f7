"""One trial's tomato, string and simulated operator, drawn from the session seed."""

from dataclasses import asdict, dataclass

import numpy as np

from rig.config import SimWorldConfig


@dataclass(frozen=True)
class Specimen:
    """Per-trial physical parameters of the simulated rig (SI-ish: mm, g, N, s)."""

    diameter_mm: float
    mass_g: float
    static_friction: float
    kinetic_friction: float
    grip_force_n: float
    string_stiffness_n_per_mm: float
    string_slack_mm: float
    operator_threshold_n: float
    operator_delay_s: float

    @property
    def radius_mm(self) -> float:
        return self.diameter_mm / 2

    @property
    def static_capacity_n(self) -> float:
        """What two fingers can hold before the fruit slides, at full pressure."""
        return 2 * self.static_friction * self.grip_force_n

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def draw_specimens(rng: np.random.Generator, ranges: SimWorldConfig, n: int) -> list:
    """Draw `n` specimens: the realistic world's tomatoes, or the ideal world's ranges.

    The ideal world draws each parameter uniform in its flat range, as the first world
    did; the realistic world draws `rig.sim.physics.tomato.Tomato`s.
    """
    if ranges.realistic:
        from rig.sim.physics.tomato import draw_tomatoes

        return draw_tomatoes(rng, ranges, n)

    def u(r):
        return rng.uniform(r[0], r[1], size=n)

    mu_s = u(ranges.static_friction)
    mu_k = mu_s * u(ranges.kinetic_ratio)
    cols = [
        u(ranges.tomato_diameter_mm),
        u(ranges.tomato_mass_g),
        mu_s,
        mu_k,
        u(ranges.grip_force_n),
        u(ranges.string_stiffness_n_per_mm),
        u(ranges.string_slack_mm),
        u(ranges.operator_threshold_n),
        u(ranges.operator_delay_s),
    ]
    return [Specimen(*(round(float(c[i]), 4) for c in cols)) for i in range(n)]
