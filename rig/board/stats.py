"""The sensor board's counters, for `rig inspect` and the trial outcome."""

from dataclasses import asdict, dataclass


@dataclass
class BoardStats:
    """What the reader saw since the driver was made; never reset, so trials can diff it."""

    frames_ok: int = 0  # sample frames accepted and published
    crc_errors: int = 0  # frames whose CRC did not match: never used
    cobs_errors: int = 0  # chunks that were not COBS, or runs with a lost delimiter
    malformed: int = 0  # CRC right but a type or length this driver does not know
    seq_gaps: int = 0  # places where sequence numbers were missing
    frames_lost: int = 0  # sample frames missing from the sequence (dropped or damaged)
    resets: int = 0  # the board restarted by itself (sequence or clock went backwards)
    stalls: int = 0  # watchdog trips: no valid frame for the stall timeout
    unplugs: int = 0  # the port went away
    reconnects: int = 0
    hellos: int = 0
    statuses: int = 0
    bytes_read: int = 0
    # raised by the board itself, from each sample's flags
    imu_failures: int = 0
    loop_overruns: int = 0
    skipped_ticks: int = 0

    @property
    def bad_frames(self) -> int:
        return self.crc_errors + self.cobs_errors + self.malformed

    def as_dict(self) -> dict[str, int]:
        return asdict(self)
