// The optional 24-bit bridge ADC for the load cell, chosen by RIG_LOADCELL at build time.
// loadcell_read() returns false when no new conversion was ready (the count repeats).
#pragma once
#include "config.h"

#if RIG_LOADCELL == RIG_LOADCELL_NAU7802
#include <Wire.h>
#include "imu.h"

#define NAU_ADDR 0x2A
#define NAU_PU_CTRL 0x00
#define NAU_CTRL1 0x01
#define NAU_CTRL2 0x02
#define NAU_ADCO_B2 0x12
#define NAU_ADC 0x15
#define NAU_PGA_PWR 0x1C
#define NAU_RR 0x01
#define NAU_PUD 0x02
#define NAU_PUA 0x04
#define NAU_PUR 0x08
#define NAU_CS 0x10
#define NAU_CR 0x20
#define NAU_AVDDS 0x80

static int32_t g_loadcell_last;

static bool nau_read_reg(uint8_t reg, uint8_t *value) {
  Wire.beginTransmission(NAU_ADDR);
  Wire.write(reg);
  if (Wire.endTransmission(false) != 0) return false;
  if (Wire.requestFrom((uint8_t)NAU_ADDR, (uint8_t)1) != 1) return false;
  *value = (uint8_t)Wire.read();
  return true;
}

static bool loadcell_init() {
  if (!mux_select(RIG_NAU7802_CHANNEL)) return false;
  if (!i2c_write_reg(NAU_ADDR, NAU_PU_CTRL, NAU_RR)) return false;
  delay(1);
  if (!i2c_write_reg(NAU_ADDR, NAU_PU_CTRL, NAU_PUD)) return false;
  uint8_t v = 0;
  for (uint8_t tries = 0; tries < 200 && !(v & NAU_PUR); tries++) {
    delay(1);
    if (!nau_read_reg(NAU_PU_CTRL, &v)) return false;
  }
  if (!(v & NAU_PUR)) return false;
  // internal LDO at 3.3 V, gain 128, 320 samples/s (a new one every 3.1 ms)
  return i2c_write_reg(NAU_ADDR, NAU_PU_CTRL, NAU_PUD | NAU_PUA | NAU_AVDDS) &&
         i2c_write_reg(NAU_ADDR, NAU_CTRL1, (0x4 << 3) | 0x7) &&
         i2c_write_reg(NAU_ADDR, NAU_CTRL2, 0x7 << 4) &&
         i2c_write_reg(NAU_ADDR, NAU_ADC, 0x30) &&  // chopper clock off, as the datasheet
         i2c_write_reg(NAU_ADDR, NAU_PGA_PWR, 0x80) &&  // PGA output bypass capacitor
         i2c_write_reg(NAU_ADDR, NAU_PU_CTRL, NAU_PUD | NAU_PUA | NAU_AVDDS | NAU_CS);
}

static bool loadcell_read(int32_t *count) {
  uint8_t status;
  *count = g_loadcell_last;
  if (!mux_select(RIG_NAU7802_CHANNEL) || !nau_read_reg(NAU_PU_CTRL, &status)) return false;
  if (!(status & NAU_CR)) return false;
  Wire.beginTransmission(NAU_ADDR);
  Wire.write(NAU_ADCO_B2);
  if (Wire.endTransmission(false) != 0) return false;
  if (Wire.requestFrom((uint8_t)NAU_ADDR, (uint8_t)3) != 3) return false;
  uint32_t raw = (uint32_t)Wire.read() << 16;
  raw |= (uint32_t)Wire.read() << 8;
  raw |= (uint32_t)Wire.read();
  g_loadcell_last = (int32_t)(raw << 8) >> 8;  // sign-extend 24 bits
  *count = g_loadcell_last;
  return true;
}

#elif RIG_LOADCELL == RIG_LOADCELL_ADS1220
#include <SPI.h>

#define ADS_RESET 0x06
#define ADS_START 0x08
#define ADS_RDATA 0x10
#define ADS_WREG(first, n) (0x40 | ((first) << 2) | ((n) - 1))

static const SPISettings ADS_SPI(2000000, MSBFIRST, SPI_MODE1);
static int32_t g_loadcell_last;

static void ads_command(const uint8_t *bytes, uint8_t n) {
  SPI.beginTransaction(ADS_SPI);
  digitalWrite(RIG_ADS1220_CS, LOW);
  for (uint8_t i = 0; i < n; i++) SPI.transfer(bytes[i]);
  digitalWrite(RIG_ADS1220_CS, HIGH);
  SPI.endTransaction();
}

static bool loadcell_init() {
  pinMode(RIG_ADS1220_CS, OUTPUT);
  digitalWrite(RIG_ADS1220_CS, HIGH);
  pinMode(RIG_ADS1220_DRDY, INPUT);
  SPI.begin();
  const uint8_t reset[] = {ADS_RESET};
  ads_command(reset, 1);
  delay(1);
  // AIN0/AIN1, gain 128; 330 samples/s continuous; ratiometric on REFP0/REFN0
  const uint8_t config[] = {ADS_WREG(0, 4), 0x0E, 0x84, 0x40, 0x00};
  ads_command(config, sizeof config);
  const uint8_t start[] = {ADS_START};
  ads_command(start, 1);
  return true;
}

static bool loadcell_read(int32_t *count) {
  *count = g_loadcell_last;
  if (digitalRead(RIG_ADS1220_DRDY) != LOW) return false;
  SPI.beginTransaction(ADS_SPI);
  digitalWrite(RIG_ADS1220_CS, LOW);
  SPI.transfer(ADS_RDATA);
  uint32_t raw = (uint32_t)SPI.transfer(0) << 16;
  raw |= (uint32_t)SPI.transfer(0) << 8;
  raw |= (uint32_t)SPI.transfer(0);
  digitalWrite(RIG_ADS1220_CS, HIGH);
  SPI.endTransaction();
  g_loadcell_last = (int32_t)(raw << 8) >> 8;  // sign-extend 24 bits
  *count = g_loadcell_last;
  return true;
}
#endif
