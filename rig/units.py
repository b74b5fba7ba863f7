"""Device units to SI at the driver edge: MPU6050 counts, 10-bit ADC counts."""

import math

GRAVITY_M_S2 = 9.80665
# MPU6050 at ±4 g and ±500 °/s (ACCEL_CONFIG = GYRO_CONFIG = 0x08)
ACCEL_LSB_PER_G = 8192.0
GYRO_LSB_PER_DPS = 65.5
ADC_FULL_SCALE = 1023
ADC_REFERENCE_V = 5.0


def accel_counts_to_m_s2(counts: float) -> float:
    return counts / ACCEL_LSB_PER_G * GRAVITY_M_S2


def gyro_counts_to_rad_s(counts: float) -> float:
    return math.radians(counts / GYRO_LSB_PER_DPS)


def accel_m_s2_to_counts(a: float) -> float:
    return a / GRAVITY_M_S2 * ACCEL_LSB_PER_G


def gyro_rad_s_to_counts(w: float) -> float:
    return math.degrees(w) * GYRO_LSB_PER_DPS


def divider_counts(r_sensor_ohm: float, r_fixed_ohm: float) -> float:
    """ADC counts of V = 5·R_fixed / (R_fixed + R_sensor), the sensor on the high side."""
    v = ADC_REFERENCE_V * r_fixed_ohm / (r_fixed_ohm + r_sensor_ohm)
    return v / ADC_REFERENCE_V * ADC_FULL_SCALE
