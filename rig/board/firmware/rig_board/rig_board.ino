// Sensor board of the tomato grasp rig: Arduino Mega 2560, three MPU6050s behind a
// TCA9548A, IR / tension / tactile on the 10-bit ADC, optionally a bridge ADC for the
// load cell; 150 Hz, framed as in frame.h (and src/rig/board/protocol.py).
//
// Timer1 only raises a flag; the reads run in loop(), so a slow I2C transaction delays
// one frame (flagged) instead of corrupting the timing of all the others.
//
// Outputs: the valve and the magnet follow the host's SET_OUTPUTS commands, which the
// host repeats every 100 ms. At boot, and when no valid command has come for 500 ms
// (host crashed, cable pulled, port closed), both fall to RIG_SAFE_OUTPUTS and the
// samples carry FLAG_HOST_SILENT until the host speaks again.

#include <Wire.h>
#include <avr/pgmspace.h>
#include <util/atomic.h>

#include "cobs.h"
#include "config.h"
#include "frame.h"
#include "imu.h"
#include "loadcell.h"

static volatile uint8_t g_ticks;  // timer ticks not yet served by loop()

ISR(TIMER1_COMPA_vect) {
  if (g_ticks < 255) g_ticks++;
}

static uint16_t g_seq;
static uint8_t g_imus_ok;
static uint8_t g_outputs;
static bool g_host_alive;
static bool g_host_silent;
static uint32_t g_last_command_ms;
static uint8_t g_status_countdown = RIG_RATE_HZ;
static StatusFrame g_status;

static uint8_t g_rx[16];
static uint8_t g_rx_len;
static bool g_rx_overflow;

// CRC-32 (ISO-HDLC, zlib's crc32 on the host): reflected 0x04C11DB7, init and final XOR
// 0xFFFFFFFF. Four bits at a time from a 16-entry table in flash: about 0.15 ms for a
// 50-byte sample at 16 MHz, where a bitwise loop costs four times that and a 256-entry
// table 1 KB of the Mega's 8 KB of RAM if not kept in flash.
static const uint32_t CRC32_NIBBLE[16] PROGMEM = {
    0x00000000UL, 0x1DB71064UL, 0x3B6E20C8UL, 0x26D930ACUL, 0x76DC4190UL, 0x6B6B51F4UL,
    0x4DB26158UL, 0x5005713CUL, 0xEDB88320UL, 0xF00F9344UL, 0xD6D6A3E8UL, 0xCB61B38CUL,
    0x9B64C2B0UL, 0x86D3D2D4UL, 0xA00AE278UL, 0xBDBDF21CUL};

static uint32_t crc32(const uint8_t *data, uint8_t len) {
  uint32_t crc = 0xFFFFFFFFUL;
  for (uint8_t i = 0; i < len; i++) {
    crc ^= data[i];
    crc = (crc >> 4) ^ pgm_read_dword(&CRC32_NIBBLE[crc & 0x0F]);
    crc = (crc >> 4) ^ pgm_read_dword(&CRC32_NIBBLE[crc & 0x0F]);
  }
  return crc ^ 0xFFFFFFFFUL;
}

static void send_frame(const void *payload, uint8_t len) {
  uint8_t raw[FRAME_MAX_PAYLOAD + FRAME_CRC_BYTES];
  uint8_t encoded[FRAME_MAX_PAYLOAD + FRAME_CRC_BYTES + 2];
  memcpy(raw, payload, len);
  uint32_t crc = crc32(raw, len);
  for (uint8_t k = 0; k < FRAME_CRC_BYTES; k++) raw[len + k] = (uint8_t)(crc >> (8 * k));
  uint8_t n = cobs_encode(raw, len + FRAME_CRC_BYTES, encoded);
  encoded[n++] = 0x00;
  Serial.write(encoded, n);
}

static void fill_header(FrameHeader *h, uint8_t type, uint8_t flags, uint32_t t_us) {
  h->type = type;
  h->flags = flags;
  h->seq = g_seq;
  h->t_us = t_us;
}

static void send_hello() {
  HelloFrame f;
  fill_header(&f.h, FRAME_HELLO, 0, micros());
  f.protocol = RIG_PROTOCOL_VERSION;
  f.version[0] = RIG_FIRMWARE_MAJOR;
  f.version[1] = RIG_FIRMWARE_MINOR;
  f.version[2] = RIG_FIRMWARE_PATCH;
  f.build_hash = RIG_BUILD_HASH;
  f.rate_centihz = (uint16_t)((F_CPU / 8UL * 100UL + (RIG_TIMER1_TOP + 1) / 2) / (RIG_TIMER1_TOP + 1));
  f.features = 0;
#if RIG_LOADCELL == RIG_LOADCELL_NAU7802
  f.features |= FEATURE_NAU7802;
#elif RIG_LOADCELL == RIG_LOADCELL_ADS1220
  f.features |= FEATURE_ADS1220;
#endif
#if RIG_OUTPUTS
  f.features |= FEATURE_OUTPUTS;
#endif
  f.imus_found = g_imus_ok;
  f.safe_outputs = RIG_SAFE_OUTPUTS;
  send_frame(&f, sizeof f);
}

static void send_status() {
  fill_header(&g_status.h, FRAME_STATUS, 0, micros());
  g_status.outputs = g_outputs;
  g_status.imus_ok = g_imus_ok;
  send_frame(&g_status, sizeof g_status);
}

static void apply_outputs(uint8_t bits) {
  g_outputs = bits & 0x03;
#if RIG_OUTPUTS
  digitalWrite(RIG_PIN_VALVE, (bits & 0x01) ? RIG_VALVE_ACTIVE_LEVEL : !RIG_VALVE_ACTIVE_LEVEL);
  digitalWrite(RIG_PIN_MAGNET, (bits & 0x02) ? RIG_MAGNET_ACTIVE_LEVEL : !RIG_MAGNET_ACTIVE_LEVEL);
#endif
}

static void handle_command(const uint8_t *chunk, uint8_t len) {
  uint8_t data[sizeof(CommandFrame) + FRAME_CRC_BYTES];
  int16_t n = cobs_decode(chunk, len, data, sizeof data);
  if (n != (int16_t)sizeof data) {
    g_status.bad_commands++;
    return;
  }
  uint32_t sent = 0;
  for (uint8_t k = 0; k < FRAME_CRC_BYTES; k++) {
    sent |= (uint32_t)data[sizeof(CommandFrame) + k] << (8 * k);
  }
  if (crc32(data, sizeof(CommandFrame)) != sent) {
    g_status.bad_commands++;
    return;
  }
  const CommandFrame *cmd = (const CommandFrame *)data;
  if (cmd->type == CMD_SET_OUTPUTS) {
    apply_outputs(cmd->arg);
    g_host_alive = true;
    g_host_silent = false;
    g_last_command_ms = millis();
  } else if (cmd->type == CMD_HELLO_REQUEST) {
    send_hello();
  } else {
    g_status.bad_commands++;
  }
}

static void poll_commands() {
  while (Serial.available() > 0) {
    uint8_t b = (uint8_t)Serial.read();
    if (b != 0x00) {
      if (g_rx_len < sizeof g_rx) {
        g_rx[g_rx_len++] = b;
      } else {
        g_rx_overflow = true;
      }
      continue;
    }
    if (g_rx_overflow) {
      g_status.bad_commands++;
    } else if (g_rx_len > 0) {
      handle_command(g_rx, g_rx_len);
    }
    g_rx_len = 0;
    g_rx_overflow = false;
  }
}

static void watch_host() {
  if (g_host_alive && millis() - g_last_command_ms > RIG_HOST_TIMEOUT_MS) {
    apply_outputs(RIG_SAFE_OUTPUTS);
    g_host_alive = false;
    g_host_silent = true;
    g_status.host_timeouts++;
  }
}

static void start_timer1() {
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    TCCR1A = 0;
    TCCR1B = 0;
    TCNT1 = 0;
    OCR1A = RIG_TIMER1_TOP;
    TCCR1B = _BV(WGM12) | _BV(CS11);  // CTC on OCR1A, prescaler 8
    TIMSK1 = _BV(OCIE1A);
  }
}

void setup() {
#if RIG_OUTPUTS
  pinMode(RIG_PIN_VALVE, OUTPUT);
  pinMode(RIG_PIN_MAGNET, OUTPUT);
#endif
  apply_outputs(RIG_SAFE_OUTPUTS);
  Serial.begin(RIG_BAUD);
  Wire.begin();
  Wire.setClock(RIG_I2C_HZ);
  Wire.setWireTimeout(RIG_I2C_TIMEOUT_US, true);
  for (uint8_t i = 0; i < RIG_IMU_COUNT; i++) {
    if (imu_init(i)) g_imus_ok |= (uint8_t)(1u << i);
  }
#if RIG_LOADCELL != RIG_LOADCELL_NONE
  loadcell_init();
#endif
  delay(50);  // gyro start-up after leaving sleep
  send_hello();
  start_timer1();
}

void loop() {
  poll_commands();
  watch_host();
  uint8_t ticks;
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    ticks = g_ticks;
    g_ticks = 0;
  }
  if (ticks == 0) return;

  SampleFrame f;
  uint32_t t_us = micros();
  uint8_t flags = 0;
  if (ticks > 1) {
    flags |= FLAG_FRAME_SKIPPED;
    g_status.skipped_ticks += ticks - 1;
  }
  for (uint8_t i = 0; i < RIG_IMU_COUNT; i++) {
    if (!imu_read(i, f.imu[i])) {
      memset(f.imu[i], 0, sizeof f.imu[i]);
      flags |= FLAG_IMU_FAILED(i);
      g_status.imu_failures[i]++;
      g_imus_ok &= (uint8_t)~(1u << i);
    }
  }
  f.adc[0] = (uint16_t)analogRead(RIG_PIN_IR);
  f.adc[1] = (uint16_t)analogRead(RIG_PIN_TENSION);
  f.adc[2] = (uint16_t)analogRead(RIG_PIN_TACTILE);
#if RIG_LOADCELL != RIG_LOADCELL_NONE
  if (!loadcell_read(&f.loadcell)) flags |= FLAG_LOADCELL_STALE;
#endif
  if (g_host_silent) flags |= FLAG_HOST_SILENT;
  if (micros() - t_us > RIG_PERIOD_US) {
    flags |= FLAG_LOOP_OVERRUN;
    g_status.loop_overruns++;
  }
  fill_header(&f.h, FRAME_SAMPLE, flags, t_us);
  send_frame(&f, sizeof f);
  g_seq++;

  if (--g_status_countdown == 0) {
    g_status_countdown = RIG_RATE_HZ;
    send_status();
    // one failed IMU a second gets a fresh setup (it may have browned out and slept)
    for (uint8_t i = 0; i < RIG_IMU_COUNT; i++) {
      if (!(g_imus_ok & (1u << i))) {
        if (imu_init(i)) g_imus_ok |= (uint8_t)(1u << i);
        break;
      }
    }
  }
}
