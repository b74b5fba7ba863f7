"""Force-sensing resistors as the datasheet describes them, and the two mechanisms that
load them: the tension sensor's interlocking halves and the tactile sensor's silicone.

An FSR's conductance is about proportional to force above its actuation force; a part
differs from the next by the part-to-part tolerance (fixed per rig), and from one loading
to the next by its repeatability; it reads higher unloading than loading at the same force
(hysteresis) and creeps up under a held load by a few per cent per decade of time (FSR 400
DS, `rig.config_sim`). The divider puts it on the high side of 10 kΩ into the 10-bit ADC.
"""

import math

from rig import units

STAND_OFF_OHM = 1e7  # FSR 400 DS: > 10 MΩ unloaded
R_FIXED_OHM = 10_000.0


class Fsr:
    """One part: force on its active area (N) in, ADC counts out."""

    def __init__(self, ohm_newton: float, activation_n: float, hysteresis: float, drift: float):
        self.ohm_newton = ohm_newton
        self.activation_n = activation_n
        self.hysteresis = hysteresis
        self.drift = drift
        self.gain = 1.0  # this loading's repeatability, set per trial
        self._loaded_s = 0.0
        self._unloading = 0.0
        self._last = 0.0
        self._peak = 0.0

    def counts(self, force_n: float, dt: float) -> float:
        change = force_n - self._last
        self._last = force_n
        if force_n <= self.activation_n:
            self._loaded_s = 0.0
            self._unloading = 0.0
            self._peak = 0.0
            return units.divider_counts(STAND_OFF_OHM, R_FIXED_OHM)
        self._loaded_s += dt
        self._peak = max(self._peak, force_n)
        # the unloading branch lies above the loading one; the memory follows the sign
        # of the force's change, on the scale of the load it carried
        step = min(1.0, abs(change) / (0.1 * self._peak + 0.02))
        target = 1.0 if change < 0 else 0.0
        if change != 0:
            self._unloading += (target - self._unloading) * step
        conductance = force_n / self.ohm_newton * self.gain
        conductance *= 1.0 + self.hysteresis * self._unloading
        conductance *= 1.0 + self.drift * math.log10(1.0 + self._loaded_s / 0.1)
        return units.divider_counts(1.0 / conductance, R_FIXED_OHM)


class PinDeadband:
    """The alignment pins' friction: the halves move only once the force beats it."""

    def __init__(self, friction_n: float) -> None:
        self.friction_n = friction_n
        self.out = 0.0

    def jolt(self, force_n: float) -> None:
        """A knock frees the pins: the halves settle where the force puts them."""
        self.out = force_n

    def __call__(self, force_n: float) -> float:
        if force_n - self.out > self.friction_n:
            self.out = force_n - self.friction_n
        elif self.out - force_n > self.friction_n:
            self.out = force_n + self.friction_n
        return self.out


class Lag:
    """A first-order lag: silicone's relaxation between a force and the FSR under it."""

    def __init__(self, time_constant_s: float) -> None:
        self.tau = time_constant_s
        self.value = 0.0

    def __call__(self, x: float, dt: float) -> float:
        self.value += (x - self.value) * (1.0 - math.exp(-dt / self.tau))
        return self.value
