"""The sensor board's wire format: the one Python description of every frame.

The firmware's `frame.h` describes the same layout in C; change both together and bump
`PROTOCOL_VERSION`. Every frame on the wire, in both directions, is

    COBS(payload ‖ CRC-32 of payload, little-endian) ‖ 0x00

so a reader resynchronises at the next 0x00 after any damage. All fields little-endian.

Board → host payloads (the first 8 bytes are the same header in all three):

    SAMPLE  0x01  "<BBHI18h3H" (+ "i")  type, flags, seq, t_us, imu[3][6], adc[3]
                                        (+ load-cell count where the bridge ADC is fitted)
    HELLO   0x02  "<BBHIBBBBIHBBB"      header, protocol, firmware major/minor/patch,
                                        build hash, rate (0.01 Hz), features, IMUs found,
                                        outputs' safe state
    STATUS  0x03  "<BBHI7HBB"           header, read failures per IMU, loop overruns,
                                        skipped ticks, bad host commands, host timeouts,
                                        outputs, IMUs working

`seq` counts sample frames only (HELLO and STATUS carry the next sample's): a gap is
lost frames, a backward jump a board reset. `t_us` is `micros()` at the start of the read
cycle and wraps at 2**32. imu rows are ax, ay, az, gx, gy, gz in raw counts.

Host → board payloads, "<BB": SET_OUTPUTS 0x10 (bit 0 valve, bit 1 magnet), also the
heartbeat; HELLO_REQUEST 0x11 (answered with a HELLO).
"""

import binascii
import struct
import zlib
from dataclasses import dataclass

from rig.board.cobs import CobsError, cobs_decode, cobs_encode

# 2: the CRC went from 16 to 32 bits. A coverage-guided fuzzer built CRC-16 collisions (54
# accepted damaged frames in 10^6 runs); a 32-bit check makes them 65,536 times rarer.
PROTOCOL_VERSION = 2
BAUD = 500_000

SAMPLE, HELLO, STATUS = 0x01, 0x02, 0x03
SET_OUTPUTS, HELLO_REQUEST = 0x10, 0x11

SAMPLE_FORMAT = struct.Struct("<BBHI18h3H")
LOADCELL_FORMAT = struct.Struct("<i")
HELLO_FORMAT = struct.Struct("<BBHIBBBBIHBBB")
STATUS_FORMAT = struct.Struct("<BBHI7HBB")
COMMAND_FORMAT = struct.Struct("<BB")
CRC_FORMAT = struct.Struct("<I")

# flags of a sample frame
FLAG_IMU_FAILED = (0x01, 0x02, 0x04)  # per IMU: its read failed, its counts are zeros
FLAG_LOOP_OVERRUN = 0x08  # this cycle took longer than the sample period
FLAG_FRAME_SKIPPED = 0x10  # at least one timer tick passed without a frame before this one
FLAG_HOST_SILENT = 0x20  # outputs are in their safe state because the host went quiet
FLAG_LOADCELL_STALE = 0x40  # the bridge ADC had no new conversion; the count repeats

# HELLO features
FEATURE_NAU7802, FEATURE_ADS1220, FEATURE_OUTPUTS = 0x01, 0x02, 0x04
OUTPUT_VALVE, OUTPUT_MAGNET = 0x01, 0x02
# the firmware's default RIG_SAFE_OUTPUTS: valve released, magnet engaged (string held)
DEFAULT_SAFE_OUTPUTS = OUTPUT_MAGNET
HOST_TIMEOUT_NS = 500_000_000  # the firmware's RIG_HOST_TIMEOUT_MS

MAX_FRAME_BYTES = 64  # longer than any frame: a run without a delimiter is damage
# t_us is read before the ≈1.6 ms cycle of three IMU reads; the 56-byte frame then needs
# 1.12 ms on the wire at 500 kBd. The clock fit's lower envelope finds when frames leave
# the board, so this is subtracted to estimate capture time.
CAPTURE_TO_WIRE_NS = 2_700_000


class FrameError(ValueError):
    """A frame that must not be used: damaged on the wire or not one we know."""


class CrcError(FrameError):
    """The frame's CRC does not match its payload."""


class MalformedFrame(FrameError):
    """The CRC matches but the type or length is not one this driver knows."""


@dataclass(frozen=True, slots=True)
class SampleFrame:
    """One 150 Hz read cycle, in the board's raw counts."""

    flags: int
    seq: int
    t_us: int
    imu: tuple[tuple[int, ...], ...]  # [3][6]: ax, ay, az, gx, gy, gz
    adc: tuple[int, int, int]  # IR, tension, tactile
    loadcell: int | None = None


@dataclass(frozen=True, slots=True)
class Hello:
    """What the firmware says about itself at boot."""

    seq: int
    t_us: int
    protocol: int
    version: tuple[int, int, int]
    build_hash: int
    rate_hz: float
    features: int
    imus_found: int
    safe_outputs: int

    @property
    def has_loadcell(self) -> bool:
        return bool(self.features & (FEATURE_NAU7802 | FEATURE_ADS1220))


@dataclass(frozen=True, slots=True)
class Status:
    """The board's own error counters, once a second."""

    seq: int
    t_us: int
    imu_failures: tuple[int, int, int]
    loop_overruns: int
    skipped_ticks: int
    bad_commands: int
    host_timeouts: int
    outputs: int
    imus_ok: int


Frame = SampleFrame | Hello | Status


def crc32(data: bytes) -> int:
    """CRC-32 (ISO-HDLC: reflected poly 0x04C11DB7, init and final XOR 0xFFFFFFFF), zlib's.

    Hamming distance 5 over every frame here: any four flipped bits are always caught.
    """
    return zlib.crc32(data)


def encode(payload: bytes) -> bytes:
    """One frame as it goes on the wire: COBS(payload ‖ CRC) and the 0x00 delimiter."""
    return cobs_encode(payload + CRC_FORMAT.pack(crc32(payload))) + b"\x00"


def decode(chunk: bytes) -> bytes:
    """The payload of one delimiter-free chunk; FrameError if it is damaged."""
    try:
        data = cobs_decode(chunk)
    except CobsError as e:
        raise FrameError(str(e)) from None
    if len(data) <= CRC_FORMAT.size:
        raise FrameError(f"{len(data)} bytes is too short for a frame")
    payload, (crc,) = data[: -CRC_FORMAT.size], CRC_FORMAT.unpack(data[-CRC_FORMAT.size :])
    if crc32(payload) != crc:
        raise CrcError(f"CRC {crc:#010x} does not match the payload's {crc32(payload):#010x}")
    return payload


def protocol1_hello(chunk: bytes) -> Hello | None:
    """The HELLO of a board still on protocol 1 (CRC-16/CCITT-FALSE frames), or None.

    Such a board's frames all fail the CRC-32, so the driver would only see damage; its
    HELLO, checked with the old CRC, lets it say which firmware to flash instead.
    """
    try:
        data = cobs_decode(chunk)
    except CobsError:
        return None
    payload, crc = data[:-2], data[-2:]
    if len(payload) != HELLO_FORMAT.size or binascii.crc_hqx(payload, 0xFFFF) != int.from_bytes(
        crc, "little"
    ):
        return None
    try:
        frame = parse(payload)
    except FrameError:
        return None
    return frame if isinstance(frame, Hello) and frame.protocol == 1 else None


def pack_sample(frame: SampleFrame) -> bytes:
    """The payload of a sample frame."""
    imu = [c for row in frame.imu for c in row]
    payload = SAMPLE_FORMAT.pack(SAMPLE, frame.flags, frame.seq, frame.t_us, *imu, *frame.adc)
    if frame.loadcell is not None:
        payload += LOADCELL_FORMAT.pack(frame.loadcell)
    return payload


def pack_hello(hello: Hello) -> bytes:
    """The payload of a HELLO frame."""
    return HELLO_FORMAT.pack(
        HELLO, 0, hello.seq, hello.t_us, hello.protocol, *hello.version, hello.build_hash,
        round(hello.rate_hz * 100), hello.features, hello.imus_found, hello.safe_outputs,
    )  # fmt: skip


def pack_status(status: Status) -> bytes:
    """The payload of a STATUS frame."""
    return STATUS_FORMAT.pack(
        STATUS, 0, status.seq, status.t_us, *status.imu_failures, status.loop_overruns,
        status.skipped_ticks, status.bad_commands, status.host_timeouts, status.outputs,
        status.imus_ok,
    )  # fmt: skip


def pack_command(kind: int, arg: int = 0) -> bytes:
    """The payload of a host → board command."""
    return COMMAND_FORMAT.pack(kind, arg)


def parse(payload: bytes) -> Frame:
    """A board → host payload as a frame; MalformedFrame if its type or length is unknown,
    or a field lies outside what the firmware can send.

    The ranges are the frame format's own (10-bit ADC counts, a 24-bit bridge count, the
    flag and feature bits that exist, zero reserved bytes): a damaged frame the CRC-32
    misses (one in 2^32) is almost always turned away by these.
    """
    if not payload:
        raise MalformedFrame("empty frame")
    kind, n = payload[0], len(payload)
    if kind == SAMPLE and n in (SAMPLE_FORMAT.size, SAMPLE_FORMAT.size + LOADCELL_FORMAT.size):
        f = SAMPLE_FORMAT.unpack_from(payload)
        loadcell = None
        if n > SAMPLE_FORMAT.size:
            (loadcell,) = LOADCELL_FORMAT.unpack_from(payload, SAMPLE_FORMAT.size)
        imu = tuple(tuple(f[4 + 6 * i : 10 + 6 * i]) for i in range(3))
        frame = SampleFrame(f[1], f[2], f[3], imu, tuple(f[22:25]), loadcell)
        _check_sample(frame)
        return frame
    if kind == HELLO and n == HELLO_FORMAT.size:
        f = HELLO_FORMAT.unpack(payload)
        hello = Hello(f[2], f[3], f[4], tuple(f[5:8]), f[8], f[9] / 100, f[10], f[11], f[12])
        _check(f[1] == 0, "HELLO's reserved byte is not 0")
        _check(not hello.features & ~_FEATURES, f"HELLO features {hello.features:#04x}")
        _check(not hello.imus_found & ~_IMU_BITS, f"HELLO IMUs {hello.imus_found:#04x}")
        _check(not hello.safe_outputs & ~_OUTPUT_BITS, f"HELLO outputs {hello.safe_outputs:#04x}")
        return hello
    if kind == STATUS and n == STATUS_FORMAT.size:
        f = STATUS_FORMAT.unpack(payload)
        status = Status(f[2], f[3], tuple(f[4:7]), f[7], f[8], f[9], f[10], f[11], f[12])
        _check(f[1] == 0, "STATUS's reserved byte is not 0")
        _check(not status.outputs & ~_OUTPUT_BITS, f"STATUS outputs {status.outputs:#04x}")
        _check(not status.imus_ok & ~_IMU_BITS, f"STATUS IMUs {status.imus_ok:#04x}")
        return status
    raise MalformedFrame(f"unknown frame: type {kind:#04x}, {n} bytes")


_SAMPLE_FLAGS = 0x7F  # bits 0-6 (FLAG_*); bit 7 is never set
_FEATURES = FEATURE_NAU7802 | FEATURE_ADS1220 | FEATURE_OUTPUTS
_IMU_BITS = 0x07  # three IMUs
_OUTPUT_BITS = OUTPUT_VALVE | OUTPUT_MAGNET
ADC_MAX = 1023  # the Mega's 10-bit analogRead
LOADCELL_LIMIT = 1 << 23  # the bridge ADC's 24-bit count, sign-extended


def _check_sample(frame: SampleFrame) -> None:
    _check(not frame.flags & ~_SAMPLE_FLAGS, f"sample flags {frame.flags:#04x}")
    for bit, row in zip(FLAG_IMU_FAILED, frame.imu, strict=True):
        _check(not frame.flags & bit or not any(row), "a failed IMU with counts (not zeros)")
    _check(max(frame.adc) <= ADC_MAX, f"ADC counts {frame.adc} above {ADC_MAX}")
    if frame.loadcell is not None:
        _check(-LOADCELL_LIMIT <= frame.loadcell < LOADCELL_LIMIT, "a load-cell count past 24 bits")


def _check(ok: bool, what: str) -> None:
    if not ok:
        raise MalformedFrame(f"the CRC matches but {what} cannot come from the firmware")


def parse_command(payload: bytes) -> tuple[int, int]:
    """A host → board payload as (kind, arg); MalformedFrame if it is not a command the
    host sends (SET_OUTPUTS with the valve and magnet bits only, HELLO_REQUEST with 0)."""
    if len(payload) != COMMAND_FORMAT.size or payload[0] not in (SET_OUTPUTS, HELLO_REQUEST):
        raise MalformedFrame(f"unknown command: {payload.hex()}")
    kind, arg = COMMAND_FORMAT.unpack(payload)
    allowed = _OUTPUT_BITS if kind == SET_OUTPUTS else 0
    _check(not arg & ~allowed, f"command {kind:#04x} with argument {arg:#04x}")
    return kind, arg


class Deframer:
    """Splits a byte stream at 0x00 delimiters into delimiter-free chunks."""

    def __init__(self) -> None:
        self._buffer = b""
        self._discarding = False
        self.overlong = 0  # runs longer than any frame (a lost delimiter), dropped

    def feed(self, data: bytes) -> list[bytes]:
        """Add received bytes; return every chunk they complete (empty chunks dropped)."""
        *chunks, rest = (self._buffer + data).split(b"\x00")
        out = []
        for chunk in chunks:
            if self._discarding:
                self._discarding = False  # the tail of a run already counted
            elif len(chunk) > MAX_FRAME_BYTES:
                self.overlong += 1
            elif chunk:
                out.append(chunk)
        if len(rest) > MAX_FRAME_BYTES:
            if not self._discarding:
                self.overlong += 1
            self._discarding, rest = True, b""
        self._buffer = rest
        return out

    def clear(self) -> None:
        """Forget a partial frame (after reopening the port)."""
        self._buffer, self._discarding = b"", False
