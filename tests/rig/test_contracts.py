"""One contract suite for every device backend: what the runner relies on."""

import pytest

from rig.config import load_rig
from rig.errors import LimitError, NotConnectedError
from rig.factory import build_rig
from rig.interfaces import Arm, DigitalOutput, Stream
from trajectories import plan_line


@pytest.fixture
def rig():
    config, _ = load_rig(None)
    import numpy as np

    from rig.sim import draw_specimens

    specimens = draw_specimens(np.random.default_rng(0), config.sim, 1)
    return build_rig(config, seed=0, specimens=specimens)


def _streams(rig):
    return [rig.board, rig.loadcell, rig.camera, rig.arm]


def test_every_device_satisfies_its_protocol(rig):
    assert isinstance(rig.arm, Arm)
    assert isinstance(rig.valve, DigitalOutput) and isinstance(rig.magnet, DigitalOutput)
    for stream in _streams(rig):
        assert isinstance(stream, Stream)


def test_streams_declare_features_before_connect_and_refuse_subscribers_until_then(rig):
    for stream in _streams(rig):
        assert stream.topic.startswith("/") and stream.features
        with pytest.raises(NotConnectedError, match="connect"):
            stream.subscribe(lambda sample: None)


def test_connected_streams_publish_their_declared_features(rig):
    rig.connect()
    got = {}
    for stream in _streams(rig):
        stream.subscribe(lambda sample, s=stream: got.setdefault(s.topic, sample))
    rig.clock.sleep_until(rig.clock.now_ns() + 200_000_000)
    for stream in _streams(rig):
        sample = got[stream.topic]
        assert isinstance(sample.payload, stream.message_type)
        if stream.message_type.__module__ == "rig.samples" and hasattr(
            stream.message_type, "model_fields"
        ):
            fields = set(stream.message_type.model_fields)
            assert {f.name for f in stream.features} <= fields
        assert sample.log_time_ns <= rig.clock.now_ns()
    rig.close()


def test_arm_refuses_before_connect_and_outside_the_workspace(rig):
    home = rig.config.motion.home.to_pose()
    far = home.with_position(home.position + [0, 500, 0])
    with pytest.raises(NotConnectedError):
        rig.arm.move(plan_line(home, far, 20, 100))
    rig.connect()
    with pytest.raises(LimitError, match="outside the workspace"):
        rig.arm.move(plan_line(home, far, 20, 100))
    too_fast = home.with_position(home.position + [-50, 0, 0])
    with pytest.raises(LimitError, match="exceeds the cap"):
        rig.arm.move(plan_line(home, too_fast, 500, 400))
    assert not rig.arm.is_moving
    rig.close()


def test_arm_follows_and_stops_on_request(rig):
    rig.connect()
    home = rig.config.motion.home.to_pose()
    target = home.with_position(home.position + [-100, 0, 0])
    rig.arm.move(plan_line(home, target, 20, 200))
    rig.clock.sleep_until(rig.clock.now_ns() + 1_000_000_000)
    assert rig.arm.is_moving
    rig.arm.stop()
    stopped_at = rig.arm.pose().x
    rig.clock.sleep_until(rig.clock.now_ns() + 1_000_000_000)
    assert not rig.arm.is_moving and rig.arm.pose().x == stopped_at
    assert home.x - 20 < stopped_at < home.x - 15  # ≈ 1 s at 20 mm/s
    rig.close()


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
    rig.close()
    assert not rig.valve.engaged  # sim.toml: valve safe state "released"
    assert rig.magnet.engaged  # magnet safe state "engaged": a stop never drops the tomato
