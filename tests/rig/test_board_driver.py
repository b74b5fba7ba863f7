"""The real ArduinoBoard driver against the simulated board on a pty.

Fault rates are seeded, so each run damages the same bytes; every wait is bounded and
waits for a condition, never for a guessed time.
"""

import os
import threading
import time

import numpy as np
import pytest

from rig.board import (
    ArduinoBoard,
    BoardBusy,
    BoardNoHello,
    BoardNotFound,
    BoardOutput,
    BoardProtocolMismatch,
    BoardReaderCrashed,
    BoardReset,
    BoardStalled,
    BoardUnplugged,
    calibrate_imu,
)
from rig.board import protocol as wire
from rig.clock import MonotonicClock
from rig.errors import ConfigError, NotConnectedError
from rig.interfaces import DigitalOutput, SensorBoard, Stream
from rig.samples import BoardReading
from rig.sim.wire.pty_board import PtyBoard


def wait_until(condition, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.005)
    return True


@pytest.fixture
def clock():
    return MonotonicClock()


@pytest.fixture
def sim(tmp_path):
    board = PtyBoard(seed=1, keep_log=True, link=str(tmp_path / "rig-board")).start()
    yield board
    board.close()


# A loaded CI machine can starve the simulator's thread for 100 ms; the tests that are
# not about stalls give the watchdog more room, the stall tests use the default.
RELAXED_STALL_S = 1.0


@pytest.fixture
def board(request, sim, clock):
    stall_s = 0.1 if "stall" in request.node.name else RELAXED_STALL_S
    driver = ArduinoBoard(sim.port, clock=clock, stall_timeout_s=stall_s, reconnect_timeout_s=5.0)
    yield driver
    driver.close()


def collect(board):
    samples, frames = [], []
    board.subscribe(samples.append)
    board.subscribe_frames(frames.append)
    return samples, frames


def test_streams_si_samples_on_the_session_clock_after_hello(sim, board):
    assert isinstance(board, Stream) and isinstance(board, SensorBoard)
    assert board.topic == "/board" and board.message_type is BoardReading
    assert {f.name for f in board.features} <= set(BoardReading.model_fields)
    with pytest.raises(NotConnectedError, match="connect"):
        board.subscribe(print)
    board.connect()
    assert board.hello.protocol == wire.PROTOCOL_VERSION and board.hello.imus_found == 0b111
    samples, _ = collect(board)
    assert wait_until(lambda: len(samples) >= 150)
    board.check()
    seqs = [s.payload.seq for s in samples]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    for s in samples:
        assert s.topic == "/board" and s.log_time_ns <= s.publish_time_ns
    accel = np.array([s.payload.accel for s in samples])
    assert np.allclose(accel[:, :, 2].mean(axis=0), 9.81, atol=1.0)  # gravity on every IMU
    assert board.counters.bad_frames == board.counters.frames_lost == 0


def _oracle(wire_log):
    """Chunks the driver must reject, and the sample frames it must accept, from what was
    written before and after the damage."""
    original = b"".join(o for o, _ in wire_log)
    damaged = b"".join(d for _, d in wire_log)
    length_at, at = {}, 0
    for o, _ in wire_log:
        length_at[at] = len(o)
        at += len(o)
    bad, intact_seqs, start = 0, [], 0
    for end in (i for i, b in enumerate(damaged) if b == 0):
        chunk = damaged[start:end]
        if chunk:
            intact = length_at.get(start) == end - start + 1 and original[start:end] == chunk
            if not intact:
                bad += 1
            else:
                frame = wire.parse(wire.decode(chunk))
                if isinstance(frame, wire.SampleFrame):
                    intact_seqs.append(frame.seq)
        start = end + 1
    return bad, intact_seqs


def test_no_damaged_frame_is_accepted_and_every_loss_is_counted(tmp_path, clock):
    with PtyBoard(corrupt=0.02, drop=0.01, seed=11, keep_log=True) as sim:
        board = ArduinoBoard(sim.port, clock=clock, stall_timeout_s=RELAXED_STALL_S)
        board.connect()
        _, frames = collect(board)
        assert wait_until(lambda: sim.frames_sent + sim.frames_dropped >= 600, 10)
        sim.stall(60_000)  # quiet, so that every byte written can be read
        assert wait_until(lambda: sim.idle and board.counters.bytes_read == sim.bytes_written, 5)
        board.close()
    assert sim.overflow_bytes == 0
    sent = {e.frame.seq: e for e in sim.log}
    assert len(sent) == len(sim.log)  # one boot, no wrap: seq identifies a frame
    for frame in frames:
        entry = sent[frame.seq]
        assert not entry.dropped and not entry.corrupted
        assert frame == entry.frame  # the counts are what the board sent
    bad, intact = _oracle(sim.wire_log)
    stats = board.counters
    assert sim.frames_corrupted > 100 and sim.frames_dropped > 2  # the faults did happen
    assert stats.bad_frames == bad
    first, last = frames[0].seq, frames[-1].seq
    assert [f.seq for f in frames] == [s for s in intact if first <= s <= last]
    assert stats.frames_lost == (last - first + 1) - len(frames)
    assert stats.seq_gaps > 0 and stats.resets == 0


def test_fitted_times_follow_a_3000_ppm_clock_on_the_pty(clock):
    with PtyBoard(drift_ppm=3000, seed=2, keep_log=True) as sim:
        board = ArduinoBoard(sim.port, clock=clock)
        board.connect()
        samples, _ = collect(board)
        assert wait_until(lambda: len(samples) >= 600, 10)
        board.close()
    capture = {e.frame.seq: clock.to_session_ns(e.capture_ns) for e in sim.log}
    errors = np.array([s.log_time_ns - capture[s.payload.seq] for s in samples[300:]]) / 1e6
    assert errors.std() < 0.5 and abs(errors.mean()) < 1.0
    assert abs(board.clock_fit.snapshot().drift_ppm - 3000) < 300


def test_a_stall_is_a_fault_within_200_ms_until_reconnect(sim, board):
    board.connect()
    samples, _ = collect(board)
    assert wait_until(lambda: len(samples) >= 30)
    sim.stall(400)
    assert wait_until(lambda: board.fault is not None, 2)
    delay_ms = (board.fault_monotonic_ns - sim.stall_began_ns) / 1e6
    assert 90 <= delay_ms <= 200
    with pytest.raises(BoardStalled, match="no frame for .* reconnect"):
        board.check()
    n = len(samples)
    assert wait_until(lambda: len(samples) > n + 10)  # the board came back by itself
    assert samples[n].payload.flags & wire.FLAG_FRAME_SKIPPED
    with pytest.raises(BoardStalled):
        board.check()  # still: the trial has a hole in it
    board.reconnect()
    board.check()
    assert board.counters.stalls == 1 and board.counters.reconnects == 1


def test_only_damaged_frames_is_a_stall_too(sim, board):
    board.connect()
    assert wait_until(lambda: board.counters.frames_ok >= 30)
    bad_before = board.counters.bad_frames
    started = time.monotonic_ns()
    sim.corrupt = 0.5  # every frame damaged, yet bytes keep coming
    assert wait_until(lambda: board.fault is not None, 2)
    with pytest.raises(BoardStalled, match="for .* ms"):
        board.check()
    assert board.counters.bad_frames > bad_before + 5
    assert (board.fault_monotonic_ns - started) / 1e6 < 400


def test_an_unplug_is_a_fault_and_reconnect_finds_the_replugged_board(sim, board):
    board.connect()
    assert wait_until(lambda: board.counters.frames_ok >= 30)
    sim.unplug()
    assert wait_until(lambda: board.fault is not None, 2)
    with pytest.raises(BoardUnplugged, match="went away.*reconnect"):
        board.check()
    # the board comes back a little later, behind the same link: reconnect backs off
    threading.Timer(0.3, sim.replug).start()
    board.reconnect()
    board.check()
    ok = board.counters.frames_ok
    assert wait_until(lambda: board.counters.frames_ok > ok + 30)
    assert sim.boots == 2 and board.counters.unplugs == 1 and board.counters.reconnects == 1


def test_a_board_reset_is_detected_and_restarts_the_clock_fit(sim, board):
    board.connect()
    samples, _ = collect(board)
    assert wait_until(lambda: board.clock_fit.snapshot().ready, 5)
    fits = board.clock_fit.resets
    sim.reset()
    assert wait_until(lambda: board.fault is not None, 2)
    with pytest.raises(BoardReset, match="restarted"):
        board.check()
    assert board.counters.resets == 1 and board.clock_fit.resets == fits + 1
    assert not board.clock_fit.snapshot().ready
    n = len(samples)
    assert wait_until(lambda: len(samples) > n + 10)
    assert samples[-1].payload.seq < 100  # counting from the new boot


def test_a_failing_subscriber_is_a_stored_crash_with_its_cause(sim, board):
    board.connect()
    board.subscribe(lambda sample: 1 / 0)
    assert board.wait_until_stopped(2)  # the reader stopped on it, and said why
    with pytest.raises(BoardReaderCrashed, match="ZeroDivisionError") as raised:
        board.check()
    assert isinstance(raised.value.__cause__, ZeroDivisionError)
    with pytest.raises(BoardReaderCrashed):
        board.subscribe(print)


def test_outputs_follow_commands_and_fall_safe_when_the_host_goes_quiet(sim, board):
    valve = BoardOutput(board, "valve", safe_state="released")
    assert isinstance(valve, DigitalOutput)
    valve.connect()  # connects the board too
    valve.engage()
    assert valve.engaged and wait_until(lambda: sim.outputs & wire.OUTPUT_VALVE)
    valve.engage()  # idempotent
    valve.release()
    assert wait_until(lambda: not sim.outputs & wire.OUTPUT_VALVE)
    valve.engage()
    assert wait_until(lambda: sim.outputs & wire.OUTPUT_VALVE)
    with pytest.raises(ConfigError, match="safe_state"):
        BoardOutput(board, "magnet", safe_state="released").connect()
    board.close()  # no more heartbeats: the firmware falls back after 500 ms
    assert wait_until(lambda: sim.host_timeouts == 1, 2)
    assert sim.outputs == wire.DEFAULT_SAFE_OUTPUTS


def test_calibration_at_rest_finds_the_gyro_bias(sim, board, clock):
    board.connect()
    assert wait_until(lambda: board.counters.frames_ok >= 300)  # the fingers have closed
    table = calibrate_imu(board, seconds=1.0)
    true_bias = sim.source.board.bias_counts
    assert np.allclose(table["gyro_bias_counts"], true_bias[:, 3:], atol=1.0)
    assert table["details"]["frames"] == 150
    board.close()
    calibrated = ArduinoBoard(
        sim.port, clock=clock, calibration=table, stall_timeout_s=RELAXED_STALL_S
    )
    with calibrated:
        samples, _ = collect(calibrated)
        assert wait_until(lambda: len(samples) >= 150)
    gyro = np.array([s.payload.gyro for s in samples])
    assert np.abs(gyro.mean(axis=0)).max() < np.radians(0.05)  # within 0.05 °/s


def test_connect_says_what_is_wrong_with_the_port(sim, board, tmp_path):
    with pytest.raises(BoardNotFound, match="dialout"):
        ArduinoBoard(str(tmp_path / "nothing")).connect()
    board.connect()
    with pytest.raises(BoardBusy, match="in use"):
        ArduinoBoard(sim.port).connect()
    master, slave = os.openpty()  # a port where nothing ever speaks
    try:
        with pytest.raises(BoardNoHello, match="flash"):
            ArduinoBoard(os.ttyname(slave), hello_timeout_s=0.2).connect()
    finally:
        os.close(slave)
        os.close(master)


@pytest.mark.hardware
def test_the_real_board_says_hello_and_streams():
    port = os.environ.get("RIG_BOARD_PORT")
    if not port:
        pytest.skip("set RIG_BOARD_PORT to the sensor board's port (/dev/serial/by-id/...)")
    with ArduinoBoard(port) as board:
        samples, _ = collect(board)
        assert wait_until(lambda: len(samples) >= 150, 5)
        board.check()
        assert board.hello.protocol == wire.PROTOCOL_VERSION


def test_a_board_on_the_crc16_firmware_is_told_to_flash_instead_of_reported_as_damage():
    """Protocol 1 framed with a CRC-16; every such frame fails the CRC-32 of protocol 2."""
    import binascii
    import pty
    import struct
    import tty

    hello = wire.HELLO_FORMAT.pack(wire.HELLO, 0, 0, 0, 1, 1, 0, 0, 0, 15000, 0, 0b111, 2)
    old_frame = wire.cobs_encode(hello + struct.pack("<H", binascii.crc_hqx(hello, 0xFFFF)))
    master, slave = pty.openpty()
    tty.setraw(slave)
    stop = threading.Event()

    def old_board() -> None:  # HELLO every 10 ms, as a board that keeps resetting would
        while not stop.is_set():
            os.write(master, old_frame + b"\x00")
            stop.wait(0.01)

    writer = threading.Thread(target=old_board, daemon=True)
    writer.start()
    board = ArduinoBoard(os.ttyname(slave), clock=MonotonicClock(), hello_timeout_s=5.0)
    try:
        with pytest.raises(BoardProtocolMismatch, match="protocol 1, this driver 2") as caught:
            board.connect()
        assert "flash the firmware" in str(caught.value)
    finally:
        stop.set()
        writer.join()
        board.close()
        os.close(master)
        os.close(slave)
