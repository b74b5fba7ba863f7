"""The `[sim]` table of a rig file: the simulated world's profile and every magnitude.

Every parameter carries its unit in its name and its source beside it. A range
`[low, high]` is drawn uniformly by whatever owns it (per rig, per session, per tomato
or per trial, as its description says). Sources named in short here:

- *MPU-6050 PS*: InvenSense MPU-6000/MPU-6050 Product Specification PS-MPU-6000A-00
  rev 3.4, tables 6.1 (gyroscope) and 6.2 (accelerometer); *MPU-6050 RM*: its Register
  Map RM-MPU-6000A-00 rev 4.2, register 26 (CONFIG, DLPF_CFG = 3).
- *FSR 400 DS*: Interlink Electronics FSR 400 Series Data Sheet (FSR 400, FSR 402):
  "Part-to-part force repeatability ±6 % (single batch)", "Single part force
  repeatability ±2 %", "Hysteresis +10 % average", "Long term drift < 5 % per log10
  (time)", actuation force about 0.1–0.2 N, stand-off resistance > 10 MΩ.
- *ITR20001 DS*: Everlight ITR20001/T reflective optical sensor data sheet: relative
  collector current against distance (a peak near 1–2 mm, then falling about as 1/d²).
- *Xie 2021*: Xie et al., "Study the Parametric Effect of Pulling Pattern on Cherry
  Tomato Harvesting Using RSM-BBD Techniques", Agriculture 11(9) 815: detachment force
  0.6–2.5 N depending on the pulling angle.
- *Dragon Skin 20 TDS*: Smooth-On technical bulletin: Shore 20A, 100 % modulus
  0.338 MPa (so a shear modulus near 0.1 MPa).
- *paper*: the rig's own paper (its hardware and data-collection sections).
- *estimate*: no datasheet states it; the value is an engineering estimate from the
  physics written beside it, to be measured on the rig.
"""

from typing import Literal

from pydantic import Field

from rig.config_section import Range, Section


class TomatoConfig(Section):
    """Cherry tomatoes, drawn per tomato; a tomato is reused for several trials."""

    # the project's reference magnitudes (cherry cultivars: 8–20 g, 20–35 mm)
    mass_g: Range = (8.0, 20.0)
    diameter_limits_mm: Range = (20.0, 35.0)
    # fruit density near that of water (tomatoes barely sink): mass → size
    density_g_cm3: Range = (0.95, 1.03)
    # across-the-fingers diameter / volume-equivalent diameter (not perfect spheres),
    # and the outline's ellipticity in the plane the fruit turns in
    shape_ratio: Range = (0.93, 1.07)
    ellipticity: Range = (0.0, 0.04)
    # effective contact modulus E* of the fruit (MPa): estimate from cherry tomato
    # compression stiffness of a few N/mm through Hertz's law
    contact_modulus_mpa: Range = (0.15, 0.5)
    # skin on knobby silicone, per tomato (reference: static near 1, kinetic lower)
    static_friction: Range = (0.85, 1.35)
    kinetic_ratio: Range = (0.8, 0.95)
    # hue on OpenCV's 0–180 scale, wrapping at red: deep red (−4, i.e. 176) through
    # ripe red (0–6) to orange-red (about 10–12); one variety, bought ripe (paper)
    hue: Range = (-4.0, 12.0)
    saturation: Range = (150.0, 235.0)
    albedo: Range = (0.55, 0.85)
    # near-infrared (940 nm) reflectance of the skin and of the green calyx: estimate
    # (fruit skin and leaf tissue both scatter strongly in the NIR plateau)
    nir_reflectance: Range = (0.54, 0.62)
    calyx_nir_reflectance: Range = (0.3, 0.45)
    # trials one tomato serves before the operator replaces it (paper: "periodically
    # replaced" after damage from repeated use)
    trials_per_tomato: tuple[int, int] = (3, 9)
    # per earlier trial of the same tomato: bruised, wetter skin (estimate)
    wear_friction_per_trial: Range = (0.01, 0.035)
    wear_modulus_per_trial: Range = (0.01, 0.03)


class GraspConfig(Section):
    """The fruit between the fingers: contact, friction, creep, rotation, settling."""

    # shear stiffness of both silicone pads together (N/mm): Dragon Skin 20 TDS
    # (G ≈ 0.1 MPa) × contact area 20–50 mm² / pad thickness 2–3 mm, × 2 contacts
    pad_shear_n_per_mm: Range = (1.5, 3.5)
    pad_damping_n_s_per_mm: float = Field(0.004, ge=0, description="pad's viscous shear")
    # interface creep below the static limit: speed at the limit (mm/s) and the force
    # ratio per decade of speed (rubber-like rate dependence; estimate)
    creep_speed_at_limit_mm_s: Range = (0.15, 0.45)
    creep_ratio_per_decade: float = Field(0.07, gt=0)
    # knobby texture: knob spacing (mm) and the friction ripple it gives (fraction)
    knob_spacing_mm: Range = (1.8, 3.0)
    knob_ripple: Range = (0.03, 0.08)
    # the fingers converge towards their tips: the grip rises by up to this fraction as
    # the fruit slides out, before it falls off past the tips (estimate from the
    # fingers' curvature and a fruit's shape), so a slip can arrest
    wedge_gain: Range = (0.0, 0.3)
    # wet and dry patches, rows of knobs: the static friction varies along the finger
    # by this fraction, over this wavelength (estimate)
    friction_patchiness: Range = (0.1, 0.3)
    patch_length_mm: Range = (2.5, 6.0)
    # the viscous part of silicone friction (N·s/mm): a slip creeps rather than jumps
    sliding_damping_n_s_per_mm: float = Field(0.012, ge=0)
    # the operator's seat: along the finger (+ towards the tips) and the calyx angle
    # off the string's line (estimate: the stand's mount places the fruit to within a
    # millimetre; the calyx by eye, tens of degrees)
    seat_offset_mm: Range = (-0.4, 0.4)
    # and across the fingers' faces, up or down from their centre line (mm): the fingers
    # centre the fruit in the plane they close in, not along their width, and the
    # operator sets its height by eye (estimate: "well positioned", to a millimetre or two)
    seat_height_mm: Range = (-1.5, 1.5)
    calyx_misalignment_deg: Range = (-40.0, 40.0)
    # settling as the pads conform when pressure comes on: towards the palm (mm), and
    # how fast (s); the interface does not slide
    settle_mm: Range = (0.0, 0.6)
    settle_time_s: Range = (0.06, 0.2)
    # torsion resisted by the two patches: (2/3)·μ·N·a each; rotation damping
    torsion_damping_n_mm_s: float = Field(0.6, gt=0, description="N·mm·s/rad")
    # the fingertips: the contact ends as the centre passes this fraction of a radius
    exit_fraction_of_radius: float = Field(1.0, gt=0)
    # grip force per contact at full pressure (N) per trial, and the supply pressure's
    # variation per session (regulator setting; estimate)
    grip_force_n: Range = (1.0, 2.8)
    supply_variation: float = Field(0.04, ge=0)


class StringConfig(Section):
    """The lab string with its silicone compliant link (paper), per trial."""

    stiffness_n_per_mm: Range = (0.03, 0.22)
    # "the string held the fruit in place" (paper): the mount hangs on it nearly taut
    slack_mm: Range = (0.0, 3.0)
    damping_n_s_per_mm: float = Field(0.0015, ge=0)


class OperatorConfig(Section):
    """The simulated operator who fires the release when tension looks high."""

    # "when tension was high" (paper): the operator presses once the string looks taut
    # enough, or once they see the fruit move in the fingers by this much (estimate)
    threshold_n: Range = (2.5, 6.0)
    sees_slide_mm: Range = (1.0, 3.0)
    delay_s: Range = (0.18, 0.45)


class PlantConfig(Section):
    """A cherry tomato on its plant: pedicel, abscission joint, swinging truss, leaves."""

    # Xie 2021: 0.6–2.5 N; lower when pulled at an angle to the pedicel
    abscission_force_n: Range = (0.9, 2.5)
    angle_weakening: float = Field(0.45, ge=0, le=1, description="fraction lost at 90°")
    pedicel_stiffness_n_per_mm: Range = (0.15, 0.5)
    pedicel_length_mm: Range = (10.0, 25.0)
    # the truss as a damped pendulum-spring at the pedicel's root (estimate: a few Hz)
    truss_stiffness_n_per_mm: Range = (0.02, 0.08)
    truss_mass_g: Range = (20.0, 60.0)
    truss_damping_ratio: Range = (0.04, 0.15)
    # leaves near the fruit: how often one sits in the camera's / the IR's view, and
    # its NIR reflectance (vegetation's NIR plateau, about 0.45–0.55)
    leaf_in_camera: float = Field(0.6, ge=0, le=1)
    leaf_in_ir: float = Field(0.35, ge=0, le=1)
    leaf_nir_reflectance: Range = (0.42, 0.55)


class ImuConfig(Section):
    """Three MPU6050s on one board: per board (rig seed) and per session (temperature)."""

    accel_offset_mg: tuple[float, float, float] = (50.0, 50.0, 80.0)  # MPU-6050 PS 6.2
    accel_offset_tempco_mg_per_c: tuple[float, float, float] = (
        0.5,
        0.5,
        0.86,
    )  # ±35/±60 mg over 70 °C
    accel_scale_tolerance: float = Field(0.03, ge=0)  # MPU-6050 PS 6.2
    accel_cross_axis: float = Field(0.02, ge=0)  # MPU-6050 PS 6.2
    accel_noise_ug_per_rthz: float = Field(400.0, ge=0)  # MPU-6050 PS 6.2
    gyro_offset_dps: float = Field(20.0, ge=0)  # MPU-6050 PS 6.1 initial ZRO tolerance
    # ZRO variation over −40…85 °C: ±20 °/s, typical (MPU-6050 PS 6.1), so a straight
    # line's slope of up to 0.16–0.33 °/s per °C (over the whole span, or from 25 °C to
    # its ends): each axis's slope is drawn from a normal of this standard deviation
    gyro_offset_tempco_dps_per_c: float = Field(0.1, ge=0)
    gyro_scale_tolerance: float = Field(0.03, ge=0)  # MPU-6050 PS 6.1
    gyro_noise_dps_per_rthz: float = Field(0.005, ge=0)  # MPU-6050 PS 6.1
    dlpf_hz: float = Field(44.0, gt=0)  # MPU-6050 RM CONFIG DLPF_CFG = 3
    mount_tilt_deg: float = Field(2.5, ge=0, description="breakout glued by hand")


class FingerConfig(Section):
    """The compliant pneumatic fingers the IMUs sit on (per rig, part to part)."""

    bending_n_per_rad: Range = (32.0, 48.0)  # at the fingertip: the first sim's 40 N/rad
    natural_hz: Range = (14.0, 24.0)  # estimate: soft finger with its silicone
    damping_ratio: Range = (0.06, 0.15)
    imu_radius_mm: float = Field(25.0, gt=0, description="IMU from the finger's hinge")
    # the fingers close until they touch the fruit, or each other
    open_gap_mm: float = Field(45.0, gt=0)
    finger_length_mm: float = Field(55.0, gt=0)
    empty_close_rad: float = Field(0.3, gt=0)
    # a bending actuator's free angle grows in proportion to its pressure: this much at
    # the working pressure with nothing in its way. It is more than where the empty
    # fingers meet (`empty_close_rad`; asin(22.5 / 55) = 0.42 rad by their geometry),
    # since they press together there at the working pressure (estimate). Below that
    # the empty fingers stop short of each other; a fruit stops them at the angle its
    # diameter leaves, and only the pressure beyond what bent them that far presses them
    # on it (contact.py)
    free_bend_rad: float = Field(0.6, gt=0)
    # with nothing between them the fingers swing shut at about this rate (the valve's
    # flow limits it) and knock together (estimate)
    empty_close_rate_rad_s: float = Field(8.0, gt=0)
    # the closing axis is not vertical: gravity sees the closing angle (estimate)
    closing_axis_tilt_deg: Range = (6.0, 14.0)
    # the fingers bend under the axial load mostly in the horizontal plane they close
    # in: the share of the bending that tilts the IMU against gravity (estimate)
    bending_gravity_share: Range = (0.05, 0.25)
    # vertically the fingers are stiffer; the fruit's weight and the string's vertical
    # pull bend them down, which gravity does see (N/rad at the tip; estimate)
    vertical_bending_n_per_rad: Range = (60.0, 120.0)
    # the sensor and camera cables tug on the fingers as the arm moves (estimate)
    cable_tug_n: Range = (0.01, 0.05)
    # the solenoid valve's switching shock at the body (m/s², Hz, s): estimate
    valve_shock_m_s2: Range = (2.0, 5.0)
    valve_shock_hz: Range = (25.0, 40.0)
    valve_shock_decay_s: float = Field(0.02, gt=0)
    pressure_time_constant_s: float = Field(0.12, gt=0)


class ArmConfig(Section):
    """The xArm's vibration while it moves: harmonics that scale with speed (estimate)."""

    vibration_m_s2_at_20_mm_s: Range = (0.03, 0.1)
    fundamental_hz_at_20_mm_s: Range = (3.0, 7.0)
    harmonics: int = Field(4, ge=1)
    # the tool wobbles about the wrist as it shakes: angular rate = vibration speed / lever
    wobble_lever_mm: Range = (150.0, 400.0)
    # the joints' harmonic drives turn the tool by their transmission error (about an
    # arcminute, at the speed harmonics above): the gyros see it (estimate)
    transmission_error_arcmin: Range = (0.5, 1.5)
    # the structure rings after every change of acceleration (start and end of a ramp)
    mode_hz: Range = (10.0, 16.0)
    mode_damping_ratio: float = Field(0.05, gt=0)


class FsrConfig(Section):
    """FSR 402 (tension, 10 kΩ divider) and FSR 400 (tactile, 10 kΩ): FSR 400 DS."""

    part_to_part: float = Field(0.06, ge=0)
    repeatability: float = Field(0.02, ge=0)
    hysteresis: float = Field(0.10, ge=0)
    drift_per_decade: Range = (0.02, 0.05)
    activation_n: Range = (0.1, 0.2)
    # resistance × force above activation (Ω·N): the first sim's curves
    fsr402_ohm_newton: float = Field(6000.0, gt=0)
    fsr400_ohm_newton: float = Field(3000.0, gt=0)
    # the tension sensor's mechanism: preload of the interlocking halves and the
    # friction of the alignment pins (a deadband that holds the halves apart after a
    # load until a knock, such as the fingertips meeting, shakes them free), N and
    # m/s² (estimate)
    tension_preload_n: Range = (0.03, 0.12)
    pin_friction_n: Range = (0.03, 0.12)
    pin_release_m_s2: float = Field(4.0, gt=0)
    # what loads the tension sensor besides the fruit: the inertia of the gripper in
    # front of it (fingers, body, valve; kg) and the cables' tug (N), both estimates
    front_mass_kg: float = Field(0.25, gt=0)
    cable_tug_n: Range = (0.02, 0.08)
    # the tactile FSR under the finger's silicone: its place along the finger from the
    # nominal contact (mm), the silicone's spread (mm) and relaxation (s)
    tactile_position_mm: Range = (-1.0, 2.5)
    silicone_spread_mm: Range = (1.5, 3.0)
    silicone_lag_s: Range = (0.01, 0.035)
    adc_noise_counts: float = Field(0.6, ge=0)  # ATmega2560 ADC: ±2 LSB absolute, ~0.5 rms


class IrConfig(Section):
    """ITR20001/T in the palm, looking between the fingers, into a 480 Ω resistor."""

    peak_distance_mm: Range = (1.2, 2.2)  # ITR20001 DS
    full_current_ma: Range = (6.0, 9.0)  # at the peak on the fruit; CTR part spread
    seat_gap_mm: Range = (5.0, 8.0)  # palm to fruit when seated (estimate)
    background_ma: Range = (0.15, 0.35)  # reflection off fingers and stand when empty
    # the room light's 940 nm at the palm, per session: indoor LED and fluorescent light
    # carry little near-infrared, and the sensor looks between the fingers (estimate; a
    # greenhouse's daylight carries far more: the plant rig file sets its own)
    ambient_ma: Range = (0.03, 0.12)
    ambient_drift: float = Field(0.15, ge=0, description="fraction over minutes")
    supply_ripple: float = Field(0.003, ge=0, description="USB 5 V, relative rms")


class CameraModelConfig(Section):
    """The USB endoscope: exposure, white balance, noise, latency, lighting, clutter."""

    light_level: Range = (0.75, 1.25)  # per session
    colour_temperature_k: Range = (3300.0, 6000.0)  # per session
    ae_target: Range = (105.0, 125.0)
    ae_rate: float = Field(0.2, gt=0, le=1, description="fraction of the error per frame")
    ae_step: float = Field(0.03, gt=0, description="relative gain step of the sensor")
    awb_time_constant_s: float = Field(1.2, gt=0)
    read_noise_dn: Range = (1.2, 2.5)
    shot_noise_dn_per_dn: Range = (0.015, 0.04)
    exposure_ms: Range = (8.0, 30.0)
    clutter_items: tuple[int, int] = (2, 7)
    # light to timestamp (kernel buffer time) and timestamp to host (ms): 50–150 ms
    # from light to host for a typical USB webcam
    timestamp_delay_ms: Range = (20.0, 45.0)
    host_delay_ms: Range = (15.0, 80.0)
    pipeline_frames: int = Field(3, ge=1, le=8, description="frames in flight")
    # frames made in a process of its own (the GIL kept worker threads from overlapping
    # the world's thread); threads where a process cannot be started
    render_process: bool = True
    render_threads: int = Field(2, ge=1, le=8, description="without render_process")


class StreamsConfig(Section):
    """What the drivers see of the board's timing: USB bursts and the clock fit."""

    usb_flush_ms: float = Field(4.096, gt=0)  # the 16U2 bridge
    host_jitter_ms: float = Field(0.6, ge=0)
    clock_fit_bias_ms: Range = (2.0, 3.0)  # one-way, unobservable (sensor-board notes)


class EnvironmentConfig(Section):
    """The lab around the rig, per session."""

    ambient_c: Range = (19.0, 27.0)
    board_warmup_c: Range = (2.0, 5.0)
    warmup_time_constant_s: Range = (600.0, 1200.0)


class SimWorldConfig(Section):
    """The simulated world: its profile and every magnitude it draws from.

    `profile = "realistic"` (the default) runs every signal through a model of its
    device; `"ideal"` is the first, clean world, kept byte for byte for tests that
    need exact figures. The flat ranges below are the ideal world's specimens.
    """

    profile: Literal["realistic", "ideal"] = "realistic"
    # where the operator ties the string: as the protocol's trial says (fixed point for
    # slip, magnet for pick, drawn per trial for the mixed protocol); `plant`: a fruit on
    # its plant, no string; `mixed` (superseded by the mixed protocol, kept so that
    # sessions recorded with it resume): the world draws each trial's mount (magnet with
    # `mixed_magnet_fraction`) into the specimen, overriding the protocol's
    mount: Literal["protocol", "mixed", "plant"] = "protocol"
    mixed_magnet_fraction: float = Field(0.5, ge=0, le=1)
    # the rig's parts (IMU biases, FSR parts, finger stiffness, lens...): the same for
    # every session of this rig file, whatever the session seed
    rig_seed: int = 20240611

    tomato_diameter_mm: Range = (20.0, 35.0)
    tomato_mass_g: Range = (8.0, 20.0)
    static_friction: Range = (0.9, 1.3)
    kinetic_ratio: Range = (0.7, 0.85)
    grip_force_n: Range = (1.0, 2.8)
    string_stiffness_n_per_mm: Range = (0.03, 0.22)
    string_slack_mm: Range = (1.0, 6.0)
    operator_threshold_n: Range = (1.4, 3.2)
    operator_delay_s: Range = (0.18, 0.45)

    tomato: TomatoConfig = TomatoConfig()
    grasp: GraspConfig = GraspConfig()
    string: StringConfig = StringConfig()
    operator: OperatorConfig = OperatorConfig()
    plant: PlantConfig = PlantConfig()
    imu: ImuConfig = ImuConfig()
    fingers: FingerConfig = FingerConfig()
    arm: ArmConfig = ArmConfig()
    fsr: FsrConfig = FsrConfig()
    ir: IrConfig = IrConfig()
    camera: CameraModelConfig = CameraModelConfig()
    streams: StreamsConfig = StreamsConfig()
    environment: EnvironmentConfig = EnvironmentConfig()

    @property
    def realistic(self) -> bool:
        return self.profile == "realistic"
