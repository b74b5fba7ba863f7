"""Bytes on the wire, as xarm-python-sdk 1.18.4 reads and writes them.

Control (port 502), Modbus-TCP-like, header big-endian, floats little-endian:
  request  `trans_id u16 | prot_id u16 | length u16 (= 1 + n) | register u8 | n bytes`
  reply    `trans_id u16 | prot_id u16 | length u16 (= 2 + m) | register u8 | status u8 | m bytes`
  feedback `trans_id | prot_id | length=15 | 0xFF | 0 | type | register | task u16 | code | µs u64`
Reports: `u32 BE length (of the whole frame) | payload`, sent continuously. The layouts
follow xarm/x3/base.py (`__handle_report_rich`, `__handle_report_real`) and the ctypes
structures of xarm/x3/report.py; `tests/test_xarm.py` checks them against the latter.
"""

import math
import struct
from dataclasses import dataclass

STATUS_ERROR = 0x40
STATUS_WARNING = 0x20
STATUS_CANNOT_MOVE = 0x10
FEEDBACK_MOTION_FINISH = 2

# fixed joint angles (rad): the fake has no kinematics, only a Cartesian TCP
JOINTS = (0.0, -0.35, -0.6, 0.0, 0.95, 0.0, 0.0)
# tcp jerk, min/max acc (mm/s²), min/max speed (mm/s); joint and rotation equivalents
TCP_LIMITS = (10000.0, 1.0, 50000.0, 0.1, 1000.0)
JOINT_LIMITS = (20.0, 0.01, 20.0, 0.0001, 3.14)
ROT_LIMITS = (2.3, 2.7)
ARM_TYPE, ARM_AXIS = 6, 6  # xArm6 (XCONF.Robot.Type.XARM6_X4)


@dataclass(frozen=True, slots=True)
class Snapshot:
    """What one report says: the controller's state at one instant."""

    state: int
    mode: int
    cmdnum: int
    pose: tuple  # mm, rad
    velocity: tuple  # mm/s
    error: int
    warning: int
    enabled: bool
    collision_sensitivity: int
    teach_sensitivity: int
    tcp_load: tuple  # kg, com x, y, z (mm)
    controller_us: int


def split_frames(buffer: bytes) -> tuple[list[bytes], bytes]:
    """Whole control frames at the front of `buffer`, and what is left of it."""
    frames = []
    while len(buffer) >= 6:
        size = struct.unpack_from(">H", buffer, 4)[0] + 6
        if len(buffer) < size:
            break
        frames.append(buffer[:size])
        buffer = buffer[size:]
    return frames, buffer


def parse_request(frame: bytes) -> tuple[int, int, int, bytes]:
    """(trans_id, prot_id, register, payload) of one control frame."""
    trans_id, prot_id, _length, register = struct.unpack_from(">HHHB", frame)
    return trans_id, prot_id, register, frame[7:]


def reply(trans_id: int, prot_id: int, register: int, status: int, data: bytes = b"") -> bytes:
    return struct.pack(">HHHBB", trans_id, prot_id, 2 + len(data), register, status) + data


def feedback(trans_id: int, prot_id: int, register: int, code: int, us: int) -> bytes:
    body = struct.pack(">BBBBHBQ", 0xFF, 0, FEEDBACK_MOTION_FINISH, register, 0, code, us)
    return struct.pack(">HHH", trans_id, prot_id, len(body)) + body


def floats(values) -> bytes:
    return struct.pack(f"<{len(values)}f", *values)


def _header(snap: Snapshot) -> bytes:
    return bytes([(snap.mode << 4) | snap.state]) + struct.pack(">H", snap.cmdnum)


def rich_report(snap: Snapshot) -> bytes:
    """Port 30002, 5 Hz: the report the SDK itself keeps (error codes live only here)."""
    motors = 0xFF if snap.enabled else 0x00
    body = (
        _header(snap)
        + floats(JOINTS)
        + floats(snap.pose)
        + floats((0.0,) * 7)  # joint torques
        + bytes([motors, motors, snap.error, snap.warning])
        + floats((0.0,) * 6)  # TCP offset
        + floats(snap.tcp_load)
        + bytes([snap.collision_sensitivity, snap.teach_sensitivity])
        + floats((0.0, 0.0, -1.0))  # gravity direction
        + bytes([ARM_TYPE, ARM_AXIS, 0, 0, 0, 0])
        + bytes(30)  # version text: the SDK ignores it here and asks GET_VERSION instead
        + floats(TCP_LIMITS)
        + floats(JOINT_LIMITS)
        + floats(ROT_LIMITS)
        + bytes(16)  # servo status and error codes
    )
    return _framed(body)


def real_report(snap: Snapshot) -> bytes:
    """Port 30003, 100 Hz: state, command count, joints, pose; no error codes."""
    body = (
        _header(snap)
        + floats(JOINTS)
        + floats(snap.pose)
        + floats((0.0,) * 7)  # joint torques
        + floats((0.0,) * 12)  # force-torque sensor: external and raw
    )
    return _framed(body)


def rt_report(snap: Snapshot) -> bytes:
    """Port 30000, 250 Hz, with the controller's µs clock; 804 bytes in SDK 1.18.4's layout."""
    speed = (*snap.velocity, 0.0, 0.0, 0.0)
    body = (
        struct.pack(">Q", snap.controller_us)
        + _header(snap)
        + bytes(17)
        + floats(JOINTS) * 4  # target angle, velocity, acceleration; actual angle
        + floats((0.0,) * 7 * 4)  # actual velocity, acceleration, current; torque
        + floats((0.0,) * 42)
        + floats(snap.pose)  # target TCP pose: the fake follows its plan exactly
        + floats(speed)
        + floats(snap.pose)  # actual TCP pose
        + floats(speed)
        + floats((0.0,) * 6 * 3)  # TCP torque, target and actual acceleration
        + floats((0.0,) * 24)
        + floats((0.0,) * 12)  # force-torque raw, external
        + bytes(48)  # monitored device and reserved
        + bytes(20)  # controller and tool GPIO
    )
    return _framed(body)


def _framed(body: bytes) -> bytes:
    return struct.pack(">I", len(body) + 4) + body


REPORTS = {30000: (250.0, rt_report), 30002: (5.0, rich_report), 30003: (100.0, real_report)}


def finite(values, fallback) -> tuple:
    """`values` with NaN or ±inf (the SDK's "leave this axis") replaced from `fallback`."""
    return tuple(v if math.isfinite(v) else f for v, f in zip(values, fallback, strict=True))
