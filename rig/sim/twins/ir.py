"""The ITR20001/T reflective sensor in the palm, looking between the fingers.

Its LED lights what is in front of it; the phototransistor's current follows the
reflector's distance (the data sheet's curve: it rises to a peak a millimetre or two out,
then falls about as 1/d²), the surface's near-infrared reflectance and how squarely it
faces the sensor, plus the lab light's infrared that the fruit does not shade, plus a
little from the fingers and the stand. The current flows into the 480 Ω resistor the ADC
reads (the paper's divider).
"""

import math

from rig import units

IR_RESISTOR_OHM = 480.0
SATURATION_V = 4.8  # the phototransistor's collector-emitter saturation below 5 V


def distance_response(d_mm: float, peak_mm: float) -> float:
    """Relative collector current against distance: 1 at the peak, 0 at contact."""
    if d_mm <= 0.0:
        return 0.0
    q = (d_mm / peak_mm) ** 2
    return 4.0 * q / ((1.0 + q) ** 2)


class IrSensor:
    """One part and its place in the palm."""

    def __init__(self, cfg, parts, world) -> None:
        def u(r):
            return float(parts.uniform(r[0], r[1]))

        self.peak_mm = u(cfg.peak_distance_mm)
        self.full_ma = u(cfg.full_current_ma)
        self.gap_mm = u(cfg.seat_gap_mm)
        self.background_ma = u(cfg.background_ma)
        self.ripple = cfg.supply_ripple
        self.world = world

    def volts(self, fruit, gripper, t_s: float, ripple: float) -> float:
        """The voltage across the resistor now."""
        w = self.world
        ambient = w.environment.ambient_ir(t_s)
        current = self.background_ma
        shade = 0.0
        if fruit is not None:
            sp = fruit.specimen
            r = sp.radius_mm
            fx, fy, fz = fruit.world_position(gripper)
            # the sensor sits in the palm, `gap` behind a seated fruit's surface
            sx = gripper[0] - r - self.gap_mm
            dx, dy, dz = fx - sx, fy - gripper[1], fz - gripper[2]
            centre = math.sqrt(dx * dx + dy * dy + dz * dz)
            # a fruit is not a sphere: the radius facing the palm turns with it
            facing = r * (1.0 + sp.ellipticity * math.cos(2.0 * fruit.psi))
            d = centre - facing
            square = math.exp(-2.0 * (dy * dy + dz * dz) / (r * r))
            # the calyx faces the palm when it points back along −X
            calyx = max(0.0, -math.cos(fruit.psi)) ** 4
            reflect = sp.nir_reflectance * (1 - calyx) + sp.calyx_nir_reflectance * calyx
            current += self.full_ma * distance_response(d, self.peak_mm) * reflect / 0.6 * square
            shade = 0.7 * math.exp(-max(d, 0.0) / 6.0)
            if sp.leaf_in_ir and fruit.truss is not None:
                # a leaf beside the fruit, swinging with the truss
                sway = fruit.truss.position[1] - fruit.truss.rest[1]
                d_leaf = 6.0 + 8.0 * sp.leaf_position + 0.3 * abs(sway)
                current += (
                    0.35
                    * self.full_ma
                    * distance_response(d_leaf, self.peak_mm)
                    * (sp.leaf_nir_reflectance / 0.6)
                )
        current = current * (1.0 + ripple) + ambient * (1.0 - shade)
        return min(SATURATION_V, current / 1000.0 * IR_RESISTOR_OHM)

    def counts(self, fruit, gripper, t_s: float, ripple: float) -> float:
        return (
            self.volts(fruit, gripper, t_s, ripple) / units.ADC_REFERENCE_V * units.ADC_FULL_SCALE
        )
