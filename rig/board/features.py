"""What the sensor board records, shared by the real driver and the simulated board."""

from rig.features import Feature

IMU_NAMES = ("left_finger", "right_finger", "body")

BOARD_FEATURES = (
    Feature("accel", "float32", (3, 3), "m/s^2", "specific force per IMU: " + ", ".join(IMU_NAMES)),
    Feature("gyro", "float32", (3, 3), "rad/s", "angular rate per IMU"),
    Feature("ir", "uint16", (), "counts", "IR reflectance, ITR20001/T with 480 Ω"),
    Feature("tension", "uint16", (), "counts", "tension FSR 402 with 10 kΩ"),
    Feature("tactile", "uint16", (), "counts", "tactile FSR 400 with 10 kΩ"),
)

LOADCELL_FEATURE = Feature(
    "loadcell_counts", "int32", (), "counts", "bridge ADC on the board (ground truth only)"
)
