// Run the built sensor-board firmware in simavr and capture what it sends on UART0.
//
//   run_firmware ELF OUT SECONDS [AT_MS HEX]...
//
// writes every byte the sketch transmits to OUT, and feeds each HEX string to the
// sketch's UART0 at AT_MS of simulated time (host commands). No I2C devices are
// attached, so the firmware must report every IMU as failed and keep its 150 Hz.
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_time.h"

static FILE *out;

static void on_tx(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  (void)param;
  fputc((int)(value & 0xFF), out);
}

int main(int argc, char **argv) {
  if (argc < 4 || (argc - 4) % 2) {
    fprintf(stderr, "usage: %s ELF OUT SECONDS [AT_MS HEX]...\n", argv[0]);
    return 2;
  }
  elf_firmware_t fw;
  memset(&fw, 0, sizeof fw);
  if (elf_read_firmware(argv[1], &fw) != 0) {
    fprintf(stderr, "cannot read %s\n", argv[1]);
    return 2;
  }
  strcpy(fw.mmcu, "atmega2560");
  fw.frequency = 16000000;
  avr_t *avr = avr_make_mcu_by_name(fw.mmcu);
  if (!avr) return 2;
  avr_init(avr);
  avr_load_firmware(avr, &fw);
  uint32_t flags = 0;
  avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
  flags &= ~AVR_UART_FLAG_STDIO;
  avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
  out = fopen(argv[2], "wb");
  if (!out) return 2;
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                          on_tx, NULL);
  avr_irq_t *rx = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
  uint64_t end_us = (uint64_t)(atof(argv[3]) * 1e6);
  int next = 4;
  for (;;) {
    int state = avr_run(avr);
    if (state == cpu_Done || state == cpu_Crashed) {
      fprintf(stderr, "the sketch stopped (state %d)\n", state);
      return 1;
    }
    uint64_t now_us = avr_cycles_to_usec(avr, avr->cycle);
    if (now_us >= end_us) break;
    if (next < argc && now_us >= (uint64_t)(atof(argv[next]) * 1000)) {
      const char *hex = argv[next + 1];
      for (size_t i = 0; hex[i] && hex[i + 1]; i += 2) {
        unsigned byte;
        sscanf(hex + i, "%2x", &byte);
        avr_raise_irq(rx, byte);
      }
      next += 2;
    }
  }
  fclose(out);
  return 0;
}
