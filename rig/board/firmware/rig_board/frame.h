// The wire format: the C twin of src/rig/board/protocol.py. Change both together and
// bump RIG_PROTOCOL_VERSION.
//
// Every frame, both directions: COBS(payload ++ CRC-32(payload), LE) ++ 0x00.
// All fields little-endian (the AVR's own order), structs packed.
//
//   SAMPLE  0x01  "<BBHI18h3H" (+ "i")  50 bytes (+ 4 with a load cell)
//   HELLO   0x02  "<BBHIBBBBIHBBB"      21 bytes
//   STATUS  0x03  "<BBHI7HBB"           24 bytes
//   host -> board "<BB": SET_OUTPUTS 0x10 (also the heartbeat), HELLO_REQUEST 0x11
#pragma once
#include <stdint.h>

#define RIG_PROTOCOL_VERSION 2  // 2: CRC-32 instead of CRC-16

#define FRAME_SAMPLE 0x01
#define FRAME_HELLO 0x02
#define FRAME_STATUS 0x03
#define CMD_SET_OUTPUTS 0x10
#define CMD_HELLO_REQUEST 0x11

// sample flags
#define FLAG_IMU_FAILED(i) (uint8_t)(1u << (i))  // that IMU's read failed: its counts are 0
#define FLAG_LOOP_OVERRUN 0x08                   // this cycle took longer than the period
#define FLAG_FRAME_SKIPPED 0x10                  // a timer tick passed without a frame
#define FLAG_HOST_SILENT 0x20                    // outputs forced safe: the host went quiet
#define FLAG_LOADCELL_STALE 0x40                 // no new bridge conversion: count repeats

// HELLO features
#define FEATURE_NAU7802 0x01
#define FEATURE_ADS1220 0x02
#define FEATURE_OUTPUTS 0x04

struct __attribute__((packed)) FrameHeader {
  uint8_t type;
  uint8_t flags;
  uint16_t seq;   // counts sample frames; HELLO and STATUS carry the next sample's
  uint32_t t_us;  // micros() at the start of the read cycle
};

struct __attribute__((packed)) SampleFrame {
  FrameHeader h;
  int16_t imu[3][6];  // ax, ay, az, gx, gy, gz raw counts (+-4 g, +-500 deg/s)
  uint16_t adc[3];    // IR, tension, tactile, 0-1023
#if RIG_LOADCELL != RIG_LOADCELL_NONE
  int32_t loadcell;  // bridge ADC count, sign-extended from 24 bits
#endif
};

struct __attribute__((packed)) HelloFrame {
  FrameHeader h;
  uint8_t protocol;
  uint8_t version[3];
  uint32_t build_hash;
  uint16_t rate_centihz;
  uint8_t features;
  uint8_t imus_found;    // bit i: IMU i answered at boot
  uint8_t safe_outputs;  // bit 0 valve, bit 1 magnet: engaged in the safe state
};

struct __attribute__((packed)) StatusFrame {
  FrameHeader h;
  uint16_t imu_failures[3];
  uint16_t loop_overruns;
  uint16_t skipped_ticks;
  uint16_t bad_commands;
  uint16_t host_timeouts;
  uint8_t outputs;
  uint8_t imus_ok;
};

struct __attribute__((packed)) CommandFrame {
  uint8_t type;
  uint8_t arg;
};

static_assert(sizeof(FrameHeader) == 8, "header layout");
static_assert(sizeof(SampleFrame) == 50 + 4 * (RIG_LOADCELL != RIG_LOADCELL_NONE), "sample");
static_assert(sizeof(HelloFrame) == 21, "HELLO layout");
static_assert(sizeof(StatusFrame) == 24, "STATUS layout");
static_assert(sizeof(CommandFrame) == 2, "command layout");

#define FRAME_MAX_PAYLOAD 56
#define FRAME_CRC_BYTES 4  // the CRC-32, little-endian, after the payload
