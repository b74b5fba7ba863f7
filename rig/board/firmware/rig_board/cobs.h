// Consistent Overhead Byte Stuffing, as in src/rig/board/cobs.py: no 0x00 inside a frame,
// so 0x00 ends it and a reader resynchronises at the next one.
#pragma once
#include <stdint.h>

// Encode len (< 254) bytes into dst (len + 1 bytes); return the encoded length.
static uint8_t cobs_encode(const uint8_t *src, uint8_t len, uint8_t *dst) {
  uint8_t code_at = 0, code = 1, out = 1;
  for (uint8_t i = 0; i < len; i++) {
    if (src[i]) {
      dst[out++] = src[i];
      code++;
    }
    if (!src[i] || code == 0xFF) {
      dst[code_at] = code;
      code_at = out++;
      code = 1;
    }
  }
  dst[code_at] = code;
  return out;
}

// Decode one delimiter-free frame into dst (cap bytes); return its length, or -1.
static int16_t cobs_decode(const uint8_t *src, uint8_t len, uint8_t *dst, uint8_t cap) {
  uint16_t i = 0;
  uint8_t out = 0;
  while (i < len) {
    uint8_t code = src[i];
    if (code == 0 || i + code > len) return -1;
    for (uint8_t k = 1; k < code; k++) {
      if (out >= cap || src[i + k] == 0) return -1;
      dst[out++] = src[i + k];
    }
    i += code;
    if (code != 0xFF && i < len) {
      if (out >= cap) return -1;
      dst[out++] = 0;
    }
  }
  return out;
}
