"""One contract suite for every device backend: what the engine relies on.

The same tests run against three rigs, each built by `rig.factory.build_rig`:

- `sim`: the in-process simulators, on virtual time;
- `wire`: the real drivers (xarm-python-sdk, pyserial, OpenCV) against the wire-level
  simulators of `rig.factory.wire_simulators`: a fake xArm controller on a loopback
  socket, the sensor board on a pty, the camera from a video file;
- `hardware`, with `pytest -m hardware`: the real rig, named by RIG_XARM_IP,
  RIG_BOARD_PORT and RIG_CAMERA_DEVICE (and RIG_LOADCELL_PORT for a serial amplifier;
  without it the load cell is the board's bridge ADC). The tests that move the arm run
  there only with RIG_HARDWARE_MOTION=1 and the workspace clear.

Waits are on the rig's own clock, so the simulated rig runs them in virtual time.
"""

import contextlib
import os
from pathlib import Path

import numpy as np
import pytest
from pydantic import BaseModel

from rig.config import SerialLoadCellConfig, load_rig
from rig.errors import LimitError, NotConnectedError
from rig.factory import build_rig, wire_simulators
from rig.interfaces import (
    Arm,
    Camera,
    Clock,
    Device,
    DigitalOutput,
    LoadCell,
    SensorBoard,
    Stream,
)
from rig.sim import draw_specimens
from trajectories import plan_line

ROOT = Path(__file__).parents[2]
# a loopback address of this process's own (the SDK's report ports are fixed), so two test
# runs on one machine never meet on a port
WIRE_HOST = f"127.{(os.getpid() >> 8) % 250 + 2}.{os.getpid() % 256}.250"
SPEED_MM_S, ACCEL_MM_S2 = 20.0, 200.0


def _sim(stack):
    config, _ = load_rig(None)
    specimens = draw_specimens(np.random.default_rng(0), config.sim, 1)
    return lambda: build_rig(config, seed=0, specimens=specimens)


def _wire(stack):
    config, _ = load_rig(None)
    specimens = draw_specimens(np.random.default_rng(0), config.sim, 1)
    sims = stack.enter_context(wire_simulators(config, 0, specimens, host=WIRE_HOST))
    return lambda: build_rig(sims.rig_config(), seed=0, person=sims.operator)


def _hardware(stack):
    env = {
        name: os.environ.get(name, "")
        for name in ("RIG_XARM_IP", "RIG_BOARD_PORT", "RIG_CAMERA_DEVICE")
    }
    missing = [name for name, value in env.items() if not value]
    if missing:
        pytest.skip(f"set {', '.join(missing)} to run the contract suite on the real rig")
    config, _ = load_rig(ROOT / "rigs" / "lab.toml")
    update = {
        "arm": config.arm.model_copy(update={"ip": env["RIG_XARM_IP"]}),
        "board": config.board.model_copy(update={"port": env["RIG_BOARD_PORT"]}),
        "camera": config.camera.model_copy(update={"device": env["RIG_CAMERA_DEVICE"]}),
    }
    if os.environ.get("RIG_LOADCELL_PORT"):
        update["loadcell"] = SerialLoadCellConfig(
            kind="serial_amplifier",
            port=os.environ["RIG_LOADCELL_PORT"],
            baud=int(os.environ.get("RIG_LOADCELL_BAUD", "115200")),
        )
    config = config.model_copy(update=update)
    return lambda: build_rig(config, seed=0)


BACKENDS = {"sim": _sim, "wire": _wire, "hardware": _hardware}


@pytest.fixture(
    scope="module",
    params=["sim", "wire", pytest.param("hardware", marks=pytest.mark.hardware)],
)
def make_rig(request):
    """Makes (not connects) a rig of one backend; the wire simulators serve the module."""
    with contextlib.ExitStack() as stack:
        yield request.param, BACKENDS[request.param](stack)


@pytest.fixture
def rig(make_rig):
    _, make = make_rig
    rig = make()
    yield rig
    rig.close()


@pytest.fixture
def moving_rig(make_rig, rig):
    if make_rig[0] == "hardware" and os.environ.get("RIG_HARDWARE_MOTION") != "1":
        pytest.skip("set RIG_HARDWARE_MOTION=1 (workspace clear, E-stop at hand) to move the arm")
    return rig


def _streams(rig):
    return [rig.board, rig.loadcell, rig.camera, rig.arm]


def wait_for(rig, done, timeout_s: float, what: str) -> None:
    """Let the rig's clock run (virtual time on the simulated rig) until `done()`."""
    clock = rig.clock
    deadline = clock.now_ns() + int(timeout_s * 1e9)
    while not done():
        if clock.now_ns() > deadline:
            pytest.fail(f"no {what} within {timeout_s:g} s")
        clock.sleep_until(clock.now_ns() + 10_000_000)


def run_for(rig, seconds: float) -> None:
    rig.clock.sleep_until(rig.clock.now_ns() + int(seconds * 1e9))


def test_every_device_satisfies_its_protocol(rig):
    assert isinstance(rig.arm, Arm) and isinstance(rig.clock, Clock)
    assert isinstance(rig.valve, DigitalOutput) and isinstance(rig.magnet, DigitalOutput)
    assert isinstance(rig.board, SensorBoard) and isinstance(rig.loadcell, LoadCell)
    assert isinstance(rig.camera, Camera)
    for device in rig.devices().values():
        assert isinstance(device, Device)
        assert isinstance(device.name, str) and device.name
        found = device.describe()  # before connect too: what it will open
        assert isinstance(found, str) and found and "\n" not in found
        counters = device.stats()
        assert all(isinstance(k, str) and type(v) is int for k, v in counters.items())
    for stream in _streams(rig):
        assert isinstance(stream, Stream)


def test_streams_declare_features_before_connect_and_refuse_subscribers_until_then(rig):
    for stream in _streams(rig):
        assert stream.topic.startswith("/") and stream.features and stream.rate_hz > 0
        if issubclass(stream.message_type, BaseModel):  # a camera's is its JPEG
            assert {f.name for f in stream.features} <= set(stream.message_type.model_fields)
        with pytest.raises(NotConnectedError, match="connect"):
            stream.subscribe(lambda sample: None)
    for device in rig.devices().values():
        device.close()  # safe before connect()


def test_connected_streams_publish_their_declared_features(rig):
    rig.connect()
    got = {}
    for stream in _streams(rig):
        stream.subscribe(lambda sample, s=stream: got.setdefault(s.topic, sample))
    wait_for(rig, lambda: len(got) == 4, 5.0, "sample on every stream")
    for stream in _streams(rig):
        sample = got[stream.topic]
        assert isinstance(sample.payload, stream.message_type)
        if isinstance(sample.payload, BaseModel):
            assert {f.name for f in stream.features} <= set(sample.payload.model_dump())
        assert sample.topic == stream.topic and sample.log_time_ns <= rig.clock.now_ns()
    rig.check()


def test_counters_never_go_back_not_even_across_connections(rig):
    before = rig.counters()
    assert all(key.startswith("device.") for key in before)
    seen: list = []
    for _ in range(2):
        rig.connect()
        seen.clear()
        unsubscribe = rig.board.subscribe(seen.append)
        wait_for(rig, lambda: len(seen) >= 30, 5.0, "30 board samples")
        unsubscribe()
        rig.check()
        for device in rig.devices().values():
            found = device.describe()
            assert isinstance(found, str) and found and "\n" not in found
        rig.close()
        after = rig.counters()
        assert after.keys() >= before.keys()
        assert all(after[key] >= value for key, value in before.items()), (before, after)
        before = after
    for device in rig.devices().values():
        device.close()  # safe twice


def test_arm_refuses_before_connect_and_outside_the_workspace(rig):
    home = rig.config.motion.home.to_pose()
    far = home.with_position(home.position + [0, 500, 0])
    with pytest.raises(NotConnectedError):
        rig.arm.move(plan_line(home, far, SPEED_MM_S, ACCEL_MM_S2))
    assert not rig.arm.is_moving
    rig.arm.stop()  # nothing of ours moves: a no-op, as Rig.safe_stop expects
    rig.connect()
    with pytest.raises(LimitError, match="outside the workspace"):
        rig.arm.move(plan_line(home, far, SPEED_MM_S, ACCEL_MM_S2))
    too_fast = home.with_position(home.position + [-50, 0, 0])
    with pytest.raises(LimitError, match="exceeds the cap"):
        rig.arm.move(plan_line(home, too_fast, 500, 400))
    assert not rig.arm.is_moving
    rig.check()


def test_arm_follows_and_stops_on_request(moving_rig):
    rig = moving_rig
    rig.connect()
    arm, clock = rig.arm, rig.clock
    start = arm.pose()
    target = start.with_position(start.position + [-100, 0, 0])
    t0 = clock.now_ns()
    arm.move(plan_line(start, target, SPEED_MM_S, ACCEL_MM_S2))
    run_for(rig, 1.0)
    assert arm.is_moving
    arm.stop()
    elapsed_s = (clock.now_ns() - t0) / 1e9
    wait_for(rig, lambda: not arm.is_moving, 0.5, "stop")
    stopped_at = arm.pose().x
    run_for(rig, 0.5)
    assert not arm.is_moving and arm.pose().x == pytest.approx(stopped_at, abs=0.01)
    travelled = start.x - stopped_at
    # never faster than asked (the ramp alone costs 1 mm); at most 0.25 s late to start
    assert SPEED_MM_S * (elapsed_s - 0.25) < travelled < SPEED_MM_S * elapsed_s
    rig.check()
    arm.move(plan_line(arm.pose(), start, 60.0, 300.0))  # back where it began
    wait_for(rig, lambda: not arm.is_moving, 5.0, "the return")
    assert arm.pose().x == pytest.approx(start.x, abs=0.5)


def test_outputs_are_idempotent_and_close_into_their_safe_states(rig):
    rig.connect()
    for output in (rig.valve, rig.magnet):
        output.engage()
        output.engage()
        assert output.engaged
        output.release()
        output.release()
        assert not output.engaged
    rig.valve.engage()
    rig.magnet.release()
    assert rig.close() == []
    safe = rig.config.outputs
    assert rig.valve.engaged == (safe.valve.safe_state == "engaged")
    assert rig.magnet.engaged == (safe.magnet.safe_state == "engaged")
    # the simulated rig and lab.toml: fingers open, and a stop never drops the tomato
    assert not rig.valve.engaged and rig.magnet.engaged
