// Build options and wiring of the sensor board. Override any of these with -D at build
// time (scripts/check_firmware.sh shows how), never by editing the sketch per rig.
#pragma once

#define RIG_FIRMWARE_MAJOR 1
#define RIG_FIRMWARE_MINOR 0
#define RIG_FIRMWARE_PATCH 0
#ifndef RIG_BUILD_HASH
#define RIG_BUILD_HASH 0x00000000UL  // the git commit, passed in by the build script
#endif

// Load cell on the board: none, a NAU7802 on mux channel 3, or an ADS1220 over SPI.
#define RIG_LOADCELL_NONE 0
#define RIG_LOADCELL_NAU7802 1
#define RIG_LOADCELL_ADS1220 2
#ifndef RIG_LOADCELL
#define RIG_LOADCELL RIG_LOADCELL_NONE
#endif

#define RIG_BAUD 500000UL  // exact divisor on a 16 MHz AVR (U2X, UBRR = 3)
#define RIG_RATE_HZ 150
// Timer1 in CTC mode, prescaler 8: 2 MHz / 13333 = 150.004 Hz
#define RIG_TIMER1_TOP ((F_CPU / 8UL) / RIG_RATE_HZ - 1)
#define RIG_PERIOD_US (1000000UL / RIG_RATE_HZ)

// I2C: TCA9548A mux, one MPU6050 (AD0 low) on each of channels 0-2
#define RIG_I2C_HZ 400000UL
#define RIG_I2C_TIMEOUT_US 3000  // a wedged bus is reset instead of hanging the loop
#define RIG_MUX_ADDR 0x70
#define RIG_MPU_ADDR 0x68
#define RIG_IMU_COUNT 3
static const uint8_t RIG_IMU_CHANNEL[RIG_IMU_COUNT] = {0, 1, 2};  // left, right, body
#define RIG_NAU7802_CHANNEL 3

// Analog inputs: IR (ITR20001/T, 480 R), tension (FSR 402, 10k), tactile (FSR 400, 10k)
#define RIG_PIN_IR A0
#define RIG_PIN_TENSION A1
#define RIG_PIN_TACTILE A2

// ADS1220 wiring (SPI on 50-53)
#define RIG_ADS1220_CS 53
#define RIG_ADS1220_DRDY 49

// Digital outputs. Each falls to its safe state at boot and whenever the host has sent
// no valid command for RIG_HOST_TIMEOUT_MS (the host repeats its command every 100 ms).
// Safe state as in the lab rig file: valve released (fingers open), magnet engaged
// (string held, so a host crash never drops the tomato).
#ifndef RIG_OUTPUTS
#define RIG_OUTPUTS 1
#endif
#define RIG_PIN_VALVE 22
#define RIG_PIN_MAGNET 23
#define RIG_VALVE_ACTIVE_LEVEL HIGH
#define RIG_MAGNET_ACTIVE_LEVEL HIGH
#ifndef RIG_SAFE_OUTPUTS
#define RIG_SAFE_OUTPUTS 0x02  // bit 0 valve, bit 1 magnet: 1 = engaged when safe
#endif
#define RIG_HOST_TIMEOUT_MS 500
