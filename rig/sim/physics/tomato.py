"""The realistic world's specimens: cherry tomatoes reused across trials, and each trial's
string, seat, operator and (on a plant) pedicel, drawn from the session seed.

A tomato's size follows from its mass and density; it serves a few trials and wears
(its skin gets slipperier and softer) before the operator takes a new one. Every number
a trial uses is in its record, so a trial's metadata says what the world was.
"""

import dataclasses
import math
from dataclasses import asdict, dataclass

import numpy as np

from rig.config_sim import SimWorldConfig

MOUNTS = ("protocol", "fixed", "magnet", "plant")


@dataclass(frozen=True)
class Tomato:
    """One trial's specimen in the realistic world (mm, g, N, s, deg)."""

    tomato_id: int
    use: int  # how many trials this tomato served before this one
    diameter_mm: float
    ellipticity: float  # (long − short) / (2 · mean) radius in the X-Z plane
    mass_g: float
    contact_modulus_mpa: float
    static_friction: float
    kinetic_friction: float
    hue: float
    saturation: float
    albedo: float
    nir_reflectance: float
    calyx_nir_reflectance: float
    grip_force_n: float
    pad_shear_n_per_mm: float
    creep_speed_at_limit_mm_s: float
    knob_spacing_mm: float
    knob_ripple: float
    wedge_gain: float
    friction_patchiness: float
    patch_length_mm: float
    patch_phase: float
    seat_offset_mm: float
    calyx_misalignment_deg: float
    settle_mm: float
    settle_time_s: float
    mount: str  # "protocol" (the protocol's choice), "fixed", "magnet" or "plant"
    string_stiffness_n_per_mm: float
    string_slack_mm: float
    operator_threshold_n: float
    operator_delay_s: float
    operator_sees_slide_mm: float
    abscission_force_n: float
    pedicel_stiffness_n_per_mm: float
    pedicel_length_mm: float
    truss_stiffness_n_per_mm: float
    truss_mass_g: float
    truss_damping_ratio: float
    leaf_in_camera: bool
    leaf_in_ir: bool
    leaf_nir_reflectance: float
    leaf_position: float  # where the leaf sits, 0..1 across the view
    # the fruit's centre above (+) or below the fingers' centre line (mm); drawn after
    # every other number of the session, so adding it left those draws as they were
    seat_height_mm: float = 0.0

    @property
    def radius_mm(self) -> float:
        return self.diameter_mm / 2

    @property
    def static_capacity_n(self) -> float:
        """What two fingers can hold before the fruit slides, at full pressure."""
        return 2 * self.static_friction * self.grip_force_n

    def as_dict(self) -> dict:
        """Every field as a number (trial metadata formats them so): `mount` becomes
        `mount_code`, its index in `MOUNTS`."""
        d = asdict(self)
        d["mount_code"] = MOUNTS.index(d.pop("mount"))
        return d


def draw_tomatoes(rng: np.random.Generator, cfg: SimWorldConfig, n: int) -> list[Tomato]:
    """Draw `n` trials' specimens, each with where its string is tied (`_mount`)."""
    t, g = cfg.tomato, cfg.grasp

    def u(r) -> float:
        return float(rng.uniform(r[0], r[1]))

    out: list[Tomato] = []
    mounts = _mounts(rng, cfg, n)
    tomato_id, left, base = 0, 0, {}
    for i in range(n):
        if left == 0:
            tomato_id += 1
            left = int(rng.integers(t.trials_per_tomato[0], t.trials_per_tomato[1] + 1))
            mass = u(t.mass_g)
            volume_cm3 = mass / u(t.density_g_cm3)
            d = (6 * volume_cm3 / math.pi) ** (1 / 3) * 10 * u(t.shape_ratio)
            mu_s = u(t.static_friction)
            base = {
                "ell": u(t.ellipticity),
                "d": min(max(d, t.diameter_limits_mm[0]), t.diameter_limits_mm[1]),
                "m": mass,
                "e": u(t.contact_modulus_mpa),
                "mu_s": mu_s,
                "ratio": u(t.kinetic_ratio),
                "hue": u(t.hue) % 180.0,
                "sat": u(t.saturation),
                "albedo": u(t.albedo),
                "nir": u(t.nir_reflectance),
                "calyx": u(t.calyx_nir_reflectance),
                "wear_mu": u(t.wear_friction_per_trial),
                "wear_e": u(t.wear_modulus_per_trial),
                "use": 0,
            }
        use = base["use"]
        base["use"] += 1
        left -= 1
        mu_s = base["mu_s"] * (1 - base["wear_mu"]) ** use
        p = cfg.plant
        out.append(
            Tomato(
                tomato_id=tomato_id,
                use=use,
                diameter_mm=round(base["d"], 3),
                ellipticity=round(base["ell"], 4),
                mass_g=round(base["m"], 3),
                contact_modulus_mpa=round(base["e"] * (1 - base["wear_e"]) ** use, 4),
                static_friction=round(mu_s, 4),
                kinetic_friction=round(mu_s * base["ratio"], 4),
                hue=round(base["hue"], 2),
                saturation=round(base["sat"], 1),
                albedo=round(base["albedo"], 3),
                # a wetter, bruised skin reflects more specularly (estimate: +2 % a use)
                nir_reflectance=round(min(0.9, base["nir"] * (1 + 0.02 * use)), 4),
                calyx_nir_reflectance=round(base["calyx"], 4),
                grip_force_n=round(u(g.grip_force_n), 4),
                pad_shear_n_per_mm=round(u(g.pad_shear_n_per_mm), 4),
                creep_speed_at_limit_mm_s=round(u(g.creep_speed_at_limit_mm_s), 4),
                knob_spacing_mm=round(u(g.knob_spacing_mm), 4),
                knob_ripple=round(u(g.knob_ripple), 4),
                wedge_gain=round(u(g.wedge_gain), 4),
                friction_patchiness=round(u(g.friction_patchiness), 4),
                patch_length_mm=round(u(g.patch_length_mm), 3),
                patch_phase=round(u((0.0, 2 * math.pi)), 4),
                seat_offset_mm=round(u(g.seat_offset_mm), 3),
                calyx_misalignment_deg=round(u(g.calyx_misalignment_deg), 2),
                settle_mm=round(u(g.settle_mm), 3),
                settle_time_s=round(u(g.settle_time_s), 4),
                mount=mounts[i],
                string_stiffness_n_per_mm=round(u(cfg.string.stiffness_n_per_mm), 4),
                string_slack_mm=round(u(cfg.string.slack_mm), 3),
                operator_threshold_n=round(u(cfg.operator.threshold_n), 4),
                operator_delay_s=round(u(cfg.operator.delay_s), 4),
                operator_sees_slide_mm=round(u(cfg.operator.sees_slide_mm), 3),
                abscission_force_n=round(u(p.abscission_force_n), 4),
                pedicel_stiffness_n_per_mm=round(u(p.pedicel_stiffness_n_per_mm), 4),
                pedicel_length_mm=round(u(p.pedicel_length_mm), 3),
                truss_stiffness_n_per_mm=round(u(p.truss_stiffness_n_per_mm), 4),
                truss_mass_g=round(u(p.truss_mass_g), 3),
                truss_damping_ratio=round(u(p.truss_damping_ratio), 4),
                leaf_in_camera=bool(rng.random() < p.leaf_in_camera),
                leaf_in_ir=bool(rng.random() < p.leaf_in_ir),
                leaf_nir_reflectance=round(u(p.leaf_nir_reflectance), 4),
                leaf_position=round(float(rng.random()), 4),
            )
        )
    heights = rng.uniform(g.seat_height_mm[0], g.seat_height_mm[1], size=n)
    return [
        dataclasses.replace(t, seat_height_mm=round(float(h), 3))
        for t, h in zip(out, heights, strict=True)
    ]


def _mounts(rng: np.random.Generator, cfg: SimWorldConfig, n: int) -> list[str]:
    """`protocol`: as the protocol says at seating; `mixed`: `mixed_magnet_fraction` of
    the trials on the magnet, the rest on the fixed point, in a drawn order."""
    if cfg.mount != "mixed":
        return [cfg.mount] * n
    magnets = int(round(n * cfg.mixed_magnet_fraction))
    order = ["magnet"] * magnets + ["fixed"] * (n - magnets)
    return [order[i] for i in rng.permutation(n)]
