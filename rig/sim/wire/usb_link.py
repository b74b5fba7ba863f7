"""The timing between the board's UART and the host's read: a drifting clock and USB bursts.

The Mega's 16U2 bridge flushes what it has every 4.096 ms, so a frame reaches the host
at the next flush after it left the board, and later still when the host is busy. The
pty simulator uses the flush schedule in real time; `synthetic_pairs` draws the whole
chain at once, so the clock fit can be measured over minutes in a fraction of a second.
"""

from dataclasses import dataclass

import numpy as np

USB_FLUSH_NS = 4_096_000
MICROS_RESOLUTION_US = 4  # micros() on a 16 MHz AVR counts in steps of 4 µs


def next_flush_ns(t_ns: int, phase_ns: int, period_ns: int = USB_FLUSH_NS) -> int:
    """The first bridge flush at or after `t_ns`."""
    k = -((phase_ns - t_ns) // period_ns)  # ceil((t − phase) / period)
    return phase_ns + k * period_ns


def device_micros(elapsed_ns: float, drift_ppm: float, boot_us: int = 0) -> int:
    """What `micros()` reads `elapsed_ns` of true time after boot, wrapped to 32 bits."""
    us = int(elapsed_ns * (1 + drift_ppm * 1e-6) // 1000)
    return (boot_us + us - us % MICROS_RESOLUTION_US) % (1 << 32)


@dataclass(frozen=True)
class SyntheticPairs:
    """Device times as sent, their true send times and their receive times on the host."""

    t_us: np.ndarray  # uint32, wraps
    send_ns: np.ndarray  # when each frame left the board (what a fit should recover)
    rx_ns: np.ndarray  # when the host read it


def synthetic_pairs(
    seconds: float,
    drift_ppm: float = 3000.0,
    seed: int = 0,
    rate_hz: float = 150.0,
    boot_us: int | None = None,
    spike_probability: float = 0.02,
    spike_mean_ms: float = 3.0,
    stall_probability: float = 0.002,
    stall_ms: tuple[float, float] = (10.0, 40.0),
) -> SyntheticPairs:
    """Draw `seconds` of 150 Hz frames through a drifting clock, USB bursts and host spikes.

    Per USB flush, the host is late by an exponential spike with `spike_probability`, or
    descheduled for `stall_ms` with `stall_probability`; reads never go back in time.
    """
    rng = np.random.default_rng([seed, 7_001])
    n = int(seconds * rate_hz)
    if boot_us is None:
        boot_us = int(rng.integers(0, 1 << 32))
    k = np.arange(n)
    # the board ticks at its nominal period by its own (fast or slow) clock
    period_true_ns = 1e9 / rate_hz / (1 + drift_ppm * 1e-6)
    origin_ns = 1_000_000_000
    send_ns = origin_ns + np.round(k * period_true_ns).astype(np.int64)
    elapsed_us = np.floor(k * period_true_ns * (1 + drift_ppm * 1e-6) / 1000).astype(np.int64)
    elapsed_us -= elapsed_us % MICROS_RESOLUTION_US
    t_us = ((boot_us + elapsed_us) % (1 << 32)).astype(np.uint32)

    phase_ns = int(rng.integers(0, USB_FLUSH_NS))
    flush_index = -((phase_ns - send_ns) // USB_FLUSH_NS)
    n_flush = int(flush_index[-1]) + 1 if n else 0
    late = np.zeros(n_flush)
    spikes = rng.random(n_flush) < spike_probability
    late[spikes] = rng.exponential(spike_mean_ms * 1e6, int(spikes.sum()))
    stalls = rng.random(n_flush) < stall_probability
    late[stalls] = rng.uniform(stall_ms[0] * 1e6, stall_ms[1] * 1e6, int(stalls.sum()))
    read_ns = phase_ns + np.arange(n_flush) * USB_FLUSH_NS + late
    read_ns = np.maximum.accumulate(read_ns).astype(np.int64)
    rx_ns = read_ns[flush_index] + rng.integers(20_000, 60_000, n)  # read() and wake-up
    return SyntheticPairs(t_us, send_ns, rx_ns)
