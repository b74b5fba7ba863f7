// Three MPU6050s behind a TCA9548A I2C mux: setup and the 14-byte burst read.
#pragma once
#include <Wire.h>
#include "config.h"

#define MPU_SMPLRT_DIV 0x19
#define MPU_CONFIG 0x1A
#define MPU_GYRO_CONFIG 0x1B
#define MPU_ACCEL_CONFIG 0x1C
#define MPU_ACCEL_XOUT_H 0x3B
#define MPU_PWR_MGMT_1 0x6B

static bool mux_select(uint8_t channel) {
  Wire.beginTransmission(RIG_MUX_ADDR);
  Wire.write((uint8_t)(1u << channel));
  return Wire.endTransmission() == 0;
}

static bool i2c_write_reg(uint8_t addr, uint8_t reg, uint8_t value) {
  Wire.beginTransmission(addr);
  Wire.write(reg);
  Wire.write(value);
  return Wire.endTransmission() == 0;
}

// Wake on the gyro's PLL, 1 kHz internal rate, 44 Hz low-pass (below the 75 Hz Nyquist
// of 150 Hz), +-500 deg/s, +-4 g.
static bool imu_init(uint8_t i) {
  return mux_select(RIG_IMU_CHANNEL[i]) && i2c_write_reg(RIG_MPU_ADDR, MPU_PWR_MGMT_1, 0x01) &&
         i2c_write_reg(RIG_MPU_ADDR, MPU_SMPLRT_DIV, 0x00) &&
         i2c_write_reg(RIG_MPU_ADDR, MPU_CONFIG, 0x03) &&
         i2c_write_reg(RIG_MPU_ADDR, MPU_GYRO_CONFIG, 0x08) &&
         i2c_write_reg(RIG_MPU_ADDR, MPU_ACCEL_CONFIG, 0x08);
}

// ax, ay, az, gx, gy, gz in raw counts; the temperature in between is skipped.
static bool imu_read(uint8_t i, int16_t out[6]) {
  if (!mux_select(RIG_IMU_CHANNEL[i])) return false;
  Wire.beginTransmission(RIG_MPU_ADDR);
  Wire.write(MPU_ACCEL_XOUT_H);
  if (Wire.endTransmission(false) != 0) return false;
  if (Wire.requestFrom((uint8_t)RIG_MPU_ADDR, (uint8_t)14) != 14) return false;
  uint8_t b[14];
  for (uint8_t k = 0; k < 14; k++) b[k] = (uint8_t)Wire.read();
  static const uint8_t at[6] = {0, 2, 4, 8, 10, 12};  // big-endian registers
  for (uint8_t k = 0; k < 6; k++) out[k] = (int16_t)(((uint16_t)b[at[k]] << 8) | b[at[k] + 1]);
  return true;
}
