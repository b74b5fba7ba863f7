"""Timestamps as the real drivers see them: a capture-time estimate and a receive time.

- The board: the host receives frames in the USB bridge's flushes (every 4.096 ms) and
  a little later when it is busy; the driver's clock fit puts the capture time within a
  constant 2–3 ms bias it cannot observe one way (the sensor-board notes).
- The camera: the kernel stamps a frame tens of milliseconds after its exposure (readout
  and the camera's own JPEG encoding), and it reaches the host later still (50–150 ms
  from light to host for a typical USB webcam).
"""

import numpy as np

from rig.config_sim import CameraModelConfig, StreamsConfig

BLOCK = 512


class UsbBursts:
    """(log, publish) times of board frames: clock-fit bias, bridge flushes, host delay."""

    def __init__(self, cfg: StreamsConfig, seed: int) -> None:
        rng = np.random.default_rng([seed, 5_000_001])
        self.flush_ns = int(cfg.usb_flush_ms * 1e6)
        self.phase_ns = int(rng.integers(0, self.flush_ns))
        self.bias_ns = int(rng.uniform(*cfg.clock_fit_bias_ms) * 1e6)
        self.jitter_ns = cfg.host_jitter_ms * 1e6
        self._rng = rng
        self._late = np.empty(0)

    def __call__(self, t_ns: int) -> tuple[int, int]:
        if len(self._late) == 0:
            self._late = (
                self._rng.exponential(self.jitter_ns, BLOCK) if self.jitter_ns else np.zeros(BLOCK)
            )
        late, self._late = self._late[0], self._late[1:]
        k = -((self.phase_ns - t_ns) // self.flush_ns)
        flush = self.phase_ns + k * self.flush_ns
        return t_ns + self.bias_ns, int(flush + late)


class CameraDelays:
    """(log, publish) times of camera frames: the kernel's stamp and the host's receipt."""

    def __init__(self, cfg: CameraModelConfig, parts: np.random.Generator, seed: int) -> None:
        self.stamp_ns = int(parts.uniform(*cfg.timestamp_delay_ms) * 1e6)
        self._rng = np.random.default_rng([seed, 5_000_002])
        self.host_ms = cfg.host_delay_ms

    def __call__(self, t_ns: int) -> tuple[int, int]:
        log = t_ns + self.stamp_ns
        return log, log + int(self._rng.uniform(*self.host_ms) * 1e6)
