"""The xArm backend: the real xarm-python-sdk against the loopback fake controller.

Every fake gets a loopback address of its own (the SDK's report ports are fixed) and
listens on its unprivileged control port, which the driver is given: no test needs root.
Waits poll real conditions with a deadline; nothing sleeps and hopes. The hardware test
at the end only reads; it runs with `pytest -m hardware` and RIG_XARM_IP set.
"""

import ctypes
import itertools
import math
import os
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from rig.clock import MonotonicClock
from rig.errors import ConfigError, LimitError, NotConnectedError
from rig.interfaces import Arm, DigitalOutput, Stream
from rig.safety import motion_check
from rig.samples import ArmState
from rig.sim.wire.fake_xarm import FakeXArm
from rig.sim.wire.fake_xarm import wire as fake_wire
from rig.sim.wire.fake_xarm.motion import Line
from rig.sim.wire.fake_xarm.server import CONTROL_PORT
from rig.xarm import XArm, XArmError, XArmOutput
from rig.xarm.report import parse_frame
from rig.xarm.sdk import open_sdk
from trajectories import Pose, Workspace, plan_line

HOME = Pose(350.0, 0.0, 250.0, 180.0, 0.0, 0.0)
WORKSPACE = Workspace((120.0, 500.0), (-120.0, 120.0), (180.0, 320.0), 80.0, 500.0)
# Loopback addresses of this process's own (the whole 127/8 is loopback on Linux), so two
# test runs on one machine never meet on a port.
_PREFIX = f"127.{(os.getpid() >> 8) % 250 + 2}.{os.getpid() % 256}"
_hosts = (f"{_PREFIX}.{n}" for n in itertools.count(2))


def wait_until(condition, timeout: float, what: str):
    """Poll `condition` every 2 ms until it is truthy; fail after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(0.002)


def follow(arm: XArm, timeout: float) -> None:
    """Poll is_moving like the runner does (every 10 ms) until the motion ends."""
    deadline = time.monotonic() + timeout
    while arm.is_moving:
        if time.monotonic() > deadline:
            pytest.fail(f"the arm was still moving after {timeout:g} s")
        time.sleep(0.01)


def line(dx: float, speed: float = 60.0, accel: float = 300.0, start: Pose = HOME):
    return plan_line(start, start.with_position(start.position + [dx, 0.0, 0.0]), speed, accel)


@pytest.fixture(autouse=True)
def default_socket_timeout():
    """The SDK sets a process-wide socket timeout; leave the process as we found it."""
    before = socket.getdefaulttimeout()
    yield
    socket.setdefaulttimeout(before)


@pytest.fixture
def fake():
    with FakeXArm(next(_hosts)) as fake:
        yield fake


def make_arm(fake: FakeXArm, **kwargs) -> XArm:
    """The driver for `fake`, on the fake's control port (the rig file's arm.control_port)."""
    return XArm(fake.host, motion_check(WORKSPACE), MonotonicClock(), **kwargs)


@pytest.fixture
def arm(fake):
    arm = make_arm(fake, home=HOME, control_port=fake.control_port)
    arm.connect()
    yield arm
    arm.close()


# --- the wire: our reading of the SDK, checked against the SDK -----------------------


def test_report_frames_match_the_sdks_own_layouts():
    from xarm.x3.report import ReportDataStructure

    pose = (301.5, -20.25, 240.0, math.radians(179.0), math.radians(-2.0), math.radians(5.0))
    snap = fake_wire.Snapshot(
        1, 0, 3, pose, (10.0, 0.0, 0.0), 31, 2, True, 4, 3, (0.35, 0, 0, 40), 7
    )
    for port, (_rate, build) in fake_wire.REPORTS.items():
        frame = build(snap)
        sdk = ReportDataStructure.create(port, is_radian=True)
        assert len(frame) == ctypes.sizeof(sdk) or port == 30002 and len(frame) == 245
        sdk.update(frame)
        assert (sdk.data_size, sdk.state, sdk.mode, sdk.cmd_num) == (len(frame), 1, 0, 3)
        assert sdk.actual_tcp_pose == pytest.approx(pose, abs=1e-4)
        if port != 30002:
            state, mode, cmdnum, ours, _ = parse_frame(port, frame)
            assert (state, mode, cmdnum) == (1, 0, 3)
            assert ours[:3] == pytest.approx(pose[:3], abs=1e-4)
            assert ours[3:] == pytest.approx((179.0, -2.0, 5.0), abs=1e-4)
    rich = ReportDataStructure.create(30002, is_radian=True)
    rich.update(fake_wire.rich_report(snap))
    assert (rich.error_code, rich.warn_code, rich.collision_sens, rich.robot_axis) == (31, 2, 4, 6)
    assert rich.tcp_payload == pytest.approx([0.35, 0, 0, 40])


def test_the_fakes_tcp_follows_a_trapezoid_and_halts_on_a_ramp():
    line_ = Line((0, 0, 0, 0, 0, 0), (30, 0, 0, 0, 0, 0), speed=60.0, accel=300.0, t0=10.0)
    assert line_.t_end == pytest.approx(10.0 + 30 / 60 + 60 / 300)
    assert line_.at(10.1) == pytest.approx((0.5 * 300 * 0.01, 30.0))  # on the ramp
    assert line_.at(10.3)[1] == pytest.approx(60.0)  # cruise
    assert line_.pose(line_.t_end)[0] == pytest.approx(30.0)
    rest = line_.halt(10.3, decel=2000.0)
    assert rest == pytest.approx(10.3 + 60 / 2000)
    assert line_.at(rest) == pytest.approx((line_.s_end, 0.0))


def test_the_fake_binds_only_to_loopback():
    with pytest.raises(ConfigError, match="loopback"):
        FakeXArm("192.168.1.200")


def test_the_fake_runs_from_the_command_line():
    host = next(_hosts)
    cmd = [sys.executable, "-m", "rig.sim.wire.fake_xarm", "--host", host]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    try:
        first = proc.stdout.readline()
        assert f"on {host}: control {CONTROL_PORT}" in first and "30003 (100 Hz)" in first
        with socket.create_connection((host, 30003), timeout=2) as report:
            report.settimeout(2)
            assert len(report.recv(4)) == 4
    finally:
        proc.terminate()
        proc.communicate(timeout=5)


def test_a_stop_ends_a_waiting_sdk_call_with_minus_9(fake):
    api = open_sdk(fake.host, fake.control_port)
    try:
        for call, args in (
            (api.motion_enable, (True,)),
            (api.set_mode, (0,)),
            (api.set_state, (0,)),
        ):
            assert call(*args) == 0
        wait_until(
            lambda: fake.state == 2 and time.monotonic() - fake.controller.ready_since > 0.15,
            2,
            "ready",
        )
        result = {}
        mover = threading.Thread(
            target=lambda: result.setdefault(
                "code", api.set_position(200, 0, 250, 180, 0, 0, speed=50, mvacc=500, wait=True)
            )
        )
        mover.start()
        wait_until(lambda: fake.state == 1, 2, "the line to start")
        assert api.set_state(4) == 0
        mover.join(timeout=5)
        assert result["code"] == -9
    finally:
        api.disconnect()


# --- the backend ---------------------------------------------------------------------


def test_the_backend_satisfies_the_protocols_and_refuses_before_connect(fake):
    arm = make_arm(fake, control_port=fake.control_port)
    assert "not connected" in arm.describe() and arm.stats() == {
        "reports": 0,
        "moves": 0,
        "faults": 0,
    }
    valve = XArmOutput(arm, "xarm_controller_gpio", 0, name="gripper valve")
    assert isinstance(arm, Arm) and isinstance(arm, Stream) and isinstance(valve, DigitalOutput)
    assert arm.topic == "/arm/state" and arm.message_type is ArmState and arm.rate_hz >= 100
    assert {f.name for f in arm.features} <= set(ArmState.model_fields)
    with pytest.raises(NotConnectedError, match="connect"):
        arm.move(line(-30))
    with pytest.raises(NotConnectedError):
        arm.subscribe(print)
    with pytest.raises(NotConnectedError, match="xArm"):
        valve.connect()
    assert not arm.is_moving
    arm.stop()  # nothing of ours moves: a no-op, as Rig.safe_stop expects
    with pytest.raises(ConfigError, match="pin 7"):
        XArmOutput(arm, "xarm_tool_gpio", 7)
    assert fake.registers == []


def test_connect_runs_the_start_up_sequence(arm, fake):
    sequence = [17, 16, 11, 19, 12]  # clean_warn, clean_error, motion_enable, set_mode, set_state
    registers = fake.registers
    at = [registers.index(r) for r in sequence]
    assert at == sorted(at)
    assert registers.index(36) > at[-1] and registers.index(37) > at[-1]  # load, sensitivity
    assert registers[-3:] == [12, 13, 15]  # set_state(0) again, then state and errors checked
    assert (fake.enabled, fake.mode, fake.state, fake.error_code) == (True, 0, 2, 0)
    assert fake.collision_sensitivity == 3
    assert fake.tcp_load == pytest.approx((0.35, 0.0, 0.0, 40.0))
    info = arm.info()
    assert info["firmware"] == "2.6.108" and info["robot_sn"] == "XS1304K21B42"
    assert info["sdk"] == "1.18.4"
    assert "firmware 2.6.108" in arm.describe() and "XS1304K21B42" in arm.describe()
    assert arm.pose().as_list() == pytest.approx(HOME.as_list(), abs=1e-3)


def test_an_unreachable_controller_says_what_to_check():
    host = next(_hosts)  # nothing listens there
    arm = XArm(host, motion_check(WORKSPACE), MonotonicClock(), control_port=CONTROL_PORT)
    with pytest.raises(XArmError, match=f"ping {host}") as caught:
        arm.connect()
    assert caught.value.code == -1 and f"port {CONTROL_PORT}" in str(caught.value)


def test_the_driver_connects_on_the_rig_files_port_and_leaves_the_sdks_default(fake):
    from xarm.core.config.x_config import XCONF

    elsewhere = XArm(fake.host, motion_check(WORKSPACE), MonotonicClock())  # 502: nobody
    with pytest.raises(XArmError, match="cannot connect"):
        elsewhere.connect()
    with make_arm(fake, control_port=fake.control_port) as arm:
        assert arm.pose().as_list() == pytest.approx(HOME.as_list(), abs=1e-3)
    assert XCONF.SocketConf.TCP_CONTROL_PORT == 502


def test_a_180_mm_pull_at_20_mm_s_reaches_its_target_at_the_drawn_speed(arm, fake):
    samples = []
    arm.subscribe(samples.append)
    pull = line(-180.0, speed=20.0, accel=200.0)
    arm.move(pull)
    follow(arm, timeout=1.5 * pull.duration_s + 2)
    assert fake.moves[-1].speed == pytest.approx(20.0) and fake.moves[-1].accel == pytest.approx(
        200.0
    )
    target = pull.end.position
    assert np.linalg.norm(np.array(arm.pose().as_list()[:3]) - target) < 0.5
    assert np.linalg.norm(np.array(fake.position) - target) < 0.5
    samples = list(samples)  # the reader goes on publishing: one snapshot for t and x
    t = np.array([s.log_time_ns for s in samples]) / 1e9
    x = np.array([s.payload.pose[0] for s in samples])
    moving = np.flatnonzero(np.abs(x - HOME.x) > 1e-3)
    t0, t1 = t[moving[0]], t[moving[-1]]
    ramp = 20.0 / 200.0
    cruise = (t > t0 + ramp + 0.2) & (t < t1 - ramp - 0.2)
    speed = -np.polyfit(t[cruise], x[cruise], 1)[0]
    assert speed == pytest.approx(20.0, rel=0.02)
    assert samples[moving[0]].payload.state == "moving" and samples[-1].payload.state == "ready"


@pytest.mark.parametrize("port, nominal_hz", [(30003, 100.0), (30000, 250.0)])
def test_arm_state_is_published_at_the_report_rate(fake, port, nominal_hz):
    poses = []
    fake.on_pose = poses.append  # the hook a physics coupling uses, on the fake's thread
    with make_arm(fake, report_port=port, control_port=fake.control_port) as arm:
        samples = []
        arm.subscribe(samples.append)
        arm.move(line(-30.0))
        follow(arm, timeout=3)
        xs = [p[0] for p in poses]
        assert HOME.x - 1 < xs[0] <= HOME.x and xs[-1] == pytest.approx(HOME.x - 30, abs=1e-3)
        assert len(xs) > 300 and all(b <= a for a, b in zip(xs, xs[1:], strict=False))
        wait_until(lambda: len(samples) > nominal_hz, 3, "a second of samples")
        t = np.array([s.log_time_ns for s in samples]) / 1e9
        rate = (len(t) - 1) / (t[-1] - t[0])
        # gaps: how long this host kept the reader thread waiting (the fake keeps its rate)
        assert rate >= 0.99 * nominal_hz and np.diff(t).max() < 0.25
        assert all(isinstance(s.payload, ArmState) and s.topic == "/arm/state" for s in samples)
        assert samples[-1].payload.pose[0] == pytest.approx(HOME.x - 30, abs=0.5)


def test_stop_mid_move_stops_the_arm_within_200_ms(arm, fake):
    arm.move(line(-30.0))
    wait_until(lambda: fake.speed > 59.0, 2, "cruise speed")
    stopped = threading.Event()
    t0 = time.monotonic()
    threading.Thread(target=lambda: (arm.stop(), stopped.set())).start()  # from another thread
    wait_until(lambda: not arm.is_moving, 0.5, "is_moving to fall")
    latency = time.monotonic() - t0
    assert stopped.wait(1) and arm.fault is None and fake.state == 4
    halted_at = wait_until(lambda: fake.halted_at, 0.5, "the TCP to come to rest")
    assert halted_at - t0 < 0.2 and latency < 0.2
    assert HOME.x - 30 < fake.position[0] < HOME.x - 1
    arm.move(plan_line(arm.pose(), HOME, 60.0, 300.0))  # state 4 → set_state(0), then moves
    follow(arm, timeout=3)
    assert arm.pose().x == pytest.approx(HOME.x, abs=0.5) and fake.ignored_moves == []


def test_a_collision_mid_pull_stops_the_arm_and_raises_c31(arm, fake):
    fake.inject_collision(after_mm=10.0)
    arm.move(line(-30.0))
    with pytest.raises(XArmError, match="C31 collision") as caught:
        follow(arm, timeout=3)
    fault = caught.value
    assert (fault.code, fault.source) == (
        31,
        "controller",
    ) and "collision_sensitivity" in fault.hint
    assert arm.fault is fault and not arm.is_moving
    assert fake.state == 4 and HOME.x - 12 < fake.position[0] < HOME.x - 10
    moves = len(fake.moves)
    with pytest.raises(XArmError, match="C31"):
        arm.move(plan_line(arm.pose(), HOME, 60.0, 300.0))  # refused until cleared
    assert len(fake.moves) == moves
    arm.clear_fault()
    arm.move(plan_line(arm.pose(), HOME, 60.0, 300.0))
    follow(arm, timeout=3)
    assert arm.pose().x == pytest.approx(HOME.x, abs=0.5)


def test_a_dropped_link_raises_with_a_hint_and_reconnect_recovers(arm, fake):
    arm.move(line(-30.0))
    wait_until(lambda: fake.state == 1, 2, "the line to start")
    old = arm.sdk
    fake.drop_link()
    with pytest.raises(XArmError, match="link to the controller lost") as caught:
        follow(arm, timeout=2)
    assert caught.value.code == -1 and "reconnect()" in caught.value.hint
    wait_until(lambda: old.get_state()[0] == -1, 3, "the SDK to return -1")
    arm.reconnect()
    assert arm.fault is None and fake.state == 2
    arm.move(plan_line(arm.pose(), HOME, 60.0, 300.0))
    follow(arm, timeout=3)
    assert arm.pose().x == pytest.approx(HOME.x, abs=0.5)


def test_a_failing_subscriber_is_stored_for_check_and_the_reader_keeps_following(arm, fake):
    arm.subscribe(lambda sample: 1 / 0)
    wait_until(lambda: arm.fault is not None, 2, "the subscriber's error to be stored")
    with pytest.raises(ZeroDivisionError):
        arm.check()
    reports = arm.stats()["reports"]
    wait_until(lambda: arm.stats()["reports"] > reports + 10, 2, "more reports")
    with pytest.raises(ZeroDivisionError):
        arm.move(line(-30.0))  # refused until cleared
    assert fake.moves == []


def test_outputs_reach_the_controller_at_once_and_survive_a_stop(arm, fake):
    valve = XArmOutput(arm, "xarm_controller_gpio", 9, name="gripper valve")
    magnet = XArmOutput(arm, "xarm_tool_gpio", 1, active_high=False, name="release magnet")
    with valve, magnet:
        assert fake.reset_outputs_when_stopped == {0: False, 1: False}
        arm.move(line(-30.0))
        wait_until(lambda: fake.state == 1, 2, "the line to start")
        valve.engage()
        valve.engage()
        magnet.engage()
        assert fake.state == 1 and fake.cgpio_outputs[9] == 1  # mid-move: not queued behind it
        assert fake.tgpio_outputs[1] == 0 and valve.engaged and magnet.engaged  # active low
        arm.stop()
        assert fake.cgpio_outputs[9] == 1 and fake.tgpio_outputs[1] == 0  # a stop drops nothing
        valve.release()
        magnet.release()
        assert fake.cgpio_outputs[9] == 0 and fake.tgpio_outputs[1] == 1
        assert not valve.engaged and not magnet.engaged
        writes = fake.gpio_writes
        assert [(w.kind, w.pin, w.value) for w in writes] == [
            ("controller", 9, 1),
            ("controller", 9, 1),  # engage() twice writes twice: the state it leaves is the same
            ("tool", 1, 0),
            ("controller", 9, 0),
            ("tool", 1, 1),
        ]
        assert all(w.sync is False for w in writes)


def test_a_trajectory_outside_the_workspace_is_refused_before_any_byte(arm, fake):
    before = len(fake.registers)
    with pytest.raises(LimitError, match="outside the workspace"):
        arm.move(line(-300.0))
    with pytest.raises(LimitError, match="exceeds the cap"):
        arm.move(line(-30.0, speed=200.0))
    assert fake.registers[before:] == [] and fake.moves == []
    with pytest.raises(LimitError, match="from the trajectory's start"):
        arm.move(line(-30.0, start=HOME.with_position(HOME.position + [0, 50, 0])))
    assert 21 not in fake.registers


# --- the real arm --------------------------------------------------------------------


@pytest.mark.hardware
def test_a_real_arm_reports_its_version_and_pose():
    """Reads only: no enable, no mode, no motion, no configuration."""
    ip = os.environ.get("RIG_XARM_IP")
    if not ip:
        pytest.skip("set RIG_XARM_IP to the controller's address")
    api = open_sdk(ip)
    try:
        assert api.connected and api.version_number >= (1, 8, 6)
        code, pose = api.get_position()
        assert code == 0 and len(pose) == 6 and all(math.isfinite(v) for v in pose)
        print(f"xArm at {ip}: {api.version}, SN {api.sn}, pose {pose}")
    finally:
        api.disconnect()


def test_the_pressure_regulator_sets_the_analogue_output_mid_move(arm, fake):
    from rig.xarm.output import XArmAnalogOutput

    regulator = XArmAnalogOutput(arm, 1, volts_at_working=4.0, max_fraction=1.5)
    with regulator:
        assert fake.analog_outputs[1] == pytest.approx(4.0, abs=0.01)  # connect: working
        arm.move(line(-30.0))
        wait_until(lambda: fake.state == 1, 2, "the line to start")
        regulator.set_fraction(1.25)
        assert fake.state == 1  # applied at once, not queued behind the pull
        assert fake.analog_outputs[1] == pytest.approx(5.0, abs=0.01)
        assert regulator.fraction == 1.25
        with pytest.raises(ConfigError, match="max_fraction"):
            regulator.set_fraction(1.6)
        assert fake.analog_outputs[1] == pytest.approx(5.0, abs=0.01)
        assert fake.analog_outputs[0] == 0.0
