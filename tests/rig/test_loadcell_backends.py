"""The real load-cell backends: the board's bridge ADC, and a serial amplifier on a pty."""

import os
import select
import subprocess
import sys
import threading
import time

import pytest
import serial

from rig.clock import MonotonicClock
from rig.errors import NotConnectedError
from rig.interfaces import LoadCell
from rig.loadcell import (
    BoardAdcLoadCell,
    LoadCellDisconnected,
    LoadCellError,
    LoadCellNoCounts,
    LoadCellNotStreaming,
    LoadCellOpenFailed,
    LoadCellStalled,
    LoadCellTareTimeout,
    SerialLoadCell,
)
from rig.loadcell.lines import LineSplitter, parse_reading
from rig.publisher import Publisher
from rig.samples import BoardReading, Sample
from rig.sim.wire.pty_loadcell import SimSerialAmplifier

WAIT_S = 5.0


def _wait_until(predicate, timeout_s: float = WAIT_S) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"condition not met within {timeout_s} s")
        time.sleep(0.005)


class FakeBoard:
    """A sensor board stream whose samples the test publishes by hand, on its own thread."""

    topic = "/board"
    rate_hz = 150.0

    def __init__(self) -> None:
        self._publisher = Publisher()
        self.connected = False
        self.seq = 0

    def connect(self) -> None:
        self.connected = True

    def close(self) -> None:
        self.connected = False

    def subscribe(self, callback):
        if not self.connected:
            raise NotConnectedError("fake board")
        return self._publisher.subscribe(callback)

    def publish(self, counts: int | None) -> Sample:
        self.seq += 1
        reading = BoardReading(
            seq=self.seq,
            device_time_us=6667 * self.seq,
            accel=[[0.0, 0.0, 9.81]] * 3,
            gyro=[[0.0, 0.0, 0.0]] * 3,
            ir=500,
            tension=100,
            tactile=50,
            loadcell_counts=counts,
        )
        sample = Sample(self.topic, 1_000_000 * self.seq, 1_000_000 * self.seq + 4_096_000, reading)
        self._publisher.publish(sample)
        return sample


@pytest.fixture
def board():
    fake = FakeBoard()
    fake.connect()
    return fake


# --- (a) the bridge ADC on the sensor board ----------------------------------------------


def test_board_adc_force_is_counts_minus_tare_times_factor_at_the_boards_times(board):
    cell = BoardAdcLoadCell(board, newtons_per_count=0.001, tare_counts=1000)
    assert isinstance(cell, LoadCell) and cell.features[0].unit == "N"
    cell.connect()
    got = []
    cell.subscribe(got.append)
    sent = [board.publish(c) for c in (1000, 3000, -500)]
    assert [s.payload.force_n for s in got] == pytest.approx([0.0, 2.0, -1.5])
    assert [(s.log_time_ns, s.publish_time_ns) for s in got] == [
        (s.log_time_ns, s.publish_time_ns) for s in sent
    ]
    assert {s.topic for s in got} == {"/loadcell"}


def test_board_adc_tare_makes_the_mean_of_the_next_samples_the_zero(board):
    cell = BoardAdcLoadCell(board, newtons_per_count=0.01, tare_counts=0)
    cell.connect()
    tare = threading.Thread(target=cell.tare, kwargs={"samples": 10, "timeout_s": WAIT_S})
    tare.start()
    _wait_until(lambda: cell.taring)
    for i in range(10):
        board.publish(2000 + 10 * (i % 2))
    tare.join(WAIT_S)
    assert not tare.is_alive() and cell.tare_counts == pytest.approx(2005)
    got = []
    cell.subscribe(got.append)
    board.publish(2105)
    assert got[0].payload.force_n == pytest.approx(1.0)


def test_board_adc_tare_without_samples_says_what_to_check(board):
    cell = BoardAdcLoadCell(board, newtons_per_count=0.01)
    cell.connect()
    with pytest.raises(LoadCellError, match="got 0 of 5 readings") as raised:
        cell.tare(samples=5, timeout_s=0.05)
    assert isinstance(raised.value, LoadCellTareTimeout) and raised.value.code == 5
    assert "rig check" in raised.value.hint


def test_board_frames_without_counts_are_a_stored_fault_not_an_error_in_the_boards_thread(board):
    cell = BoardAdcLoadCell(board, newtons_per_count=0.01)
    cell.connect()
    for _ in range(15):  # 0.1 s of frames at 150 Hz; none raises into the board's reader
        board.publish(None)
    with pytest.raises(LoadCellError, match="carry no load-cell count") as raised:
        cell.check()
    assert isinstance(raised.value, LoadCellNoCounts) and raised.value.code == 2
    assert "firmware" in raised.value.hint
    assert cell.missing == 15


def test_board_adc_needs_the_board_connected_first():
    cell = BoardAdcLoadCell(FakeBoard(), newtons_per_count=0.01)
    with pytest.raises(LoadCellError, match="board is not connected") as raised:
        cell.connect()
    assert isinstance(raised.value, LoadCellNotStreaming) and raised.value.code == 7
    with pytest.raises(NotConnectedError):
        cell.subscribe(lambda sample: None)


def test_board_adc_failing_subscriber_is_stored_and_reraised(board):
    cell = BoardAdcLoadCell(board, newtons_per_count=0.01)
    cell.connect()
    cell.subscribe(lambda sample: 1 / 0)
    board.publish(10)
    with pytest.raises(LoadCellError, match="ZeroDivisionError"):
        cell.check()


def test_board_adc_close_stops_republishing(board):
    cell = BoardAdcLoadCell(board, newtons_per_count=0.01)
    cell.connect()
    got = []
    cell.subscribe(got.append)
    board.publish(1)
    cell.close()
    board.publish(2)
    assert len(got) == 1


# --- (b) a line-based serial amplifier, on the pty simulator ----------------------------


def test_amplifier_lines_parse_with_or_without_a_unit():
    assert parse_reading(b"  1.234 N") == (1.234, "N")
    assert parse_reading(b"+0001.234") == (1.234, None)
    assert parse_reading(b"-12.5kg") == (-12.5, "kg")
    assert parse_reading(b"- 0.5 N") == (-0.5, "N")
    assert parse_reading(b"1.2e-3 kN") == (0.0012, "kN")
    for bad in (b"OL", b"-----", b"1.2.3", b"1 2", b"", b"\xff\xfe1.0", b"N 1.0"):
        assert parse_reading(bad) is None, bad


def test_line_splitter_drops_the_first_partial_line_and_overlong_ones():
    splitter = LineSplitter()
    lines, _ = splitter.feed(b"34 N\r\n1.0 N\r\n2.")
    assert [line for line, _ in lines] == [b"1.0 N"]
    lines, overlong = splitter.feed(b"0 N\r\n" + b"x" * 300)
    assert [line for line, _ in lines] == [b"2.0 N"] and overlong == 1
    lines, _ = splitter.feed(b"xxx\r\n3.0 N\r\n")
    assert [line for line, _ in lines] == [b"3.0 N"]


@pytest.fixture
def clock():
    return MonotonicClock()


def _amplifier(**kwargs):
    return SimSerialAmplifier(**{"rate_hz": 200.0, **kwargs}).start()


def test_serial_readings_are_parsed_scaled_and_stamped_on_the_session_clock(clock):
    with _amplifier(value=lambda t: 1.0 + t, line_format="  {:.3f} N\r\n") as sim:
        cell = SerialLoadCell(sim.port, 115_200, 2.0, clock, stall_timeout_s=WAIT_S)
        assert isinstance(cell, LoadCell)
        got = []
        with cell:
            cell.subscribe(got.append)
            _wait_until(lambda: len(got) >= 40)
            cell.check()
        forces = [s.payload.force_n for s in got[:40]]
        # consecutive lines are 1/200 s apart in the simulator's value, ×2 N per unit
        steps = [b - a for a, b in zip(forces, forces[1:], strict=False)]
        assert steps == pytest.approx([0.01] * 39, abs=1e-6)
        assert all(s.log_time_ns <= s.publish_time_ns <= clock.now_ns() for s in got)
        assert cell.unit == "N" and cell.malformed == 0


def test_serial_malformed_lines_are_counted_not_accepted(clock):
    with _amplifier(value=lambda t: 0.5, line_format="  {:.3f} N\r\n") as sim:
        cell = SerialLoadCell(sim.port, 115_200, 2.0, clock, stall_timeout_s=WAIT_S)
        got = []
        with cell:
            cell.subscribe(got.append)
            _wait_until(lambda: len(got) >= 5)
            sim.send_garbage(b"OL", b"#$%", b"1.2.3", b"4.0 lb")  # lb: the unit changed
            _wait_until(lambda: cell.malformed == 4)
            before = len(got)
            _wait_until(lambda: len(got) >= before + 5)
            cell.check()
        assert {s.payload.force_n for s in got} == {1.0}
        assert cell.last_malformed == b"4.0 lb"
        assert "4 malformed" in cell.describe()


def test_serial_stall_is_a_fault_with_a_hint(clock):
    with _amplifier() as sim:
        cell = SerialLoadCell(sim.port, 115_200, 1.0, clock, stall_timeout_s=0.2)
        got = []
        cell.connect()
        cell.subscribe(got.append)
        _wait_until(lambda: len(got) >= 5)
        sim.stall()
        assert cell.wait_until_stopped(WAIT_S)
        with pytest.raises(LoadCellStalled, match="no valid reading for") as raised:
            cell.check()
        assert "streaming continuously" in raised.value.hint
        with pytest.raises(LoadCellStalled):
            cell.subscribe(lambda sample: None)
        cell.close()


def test_serial_lines_that_never_parse_are_a_stall_too(clock):
    with _amplifier(line_format="OL\r\n") as sim:
        cell = SerialLoadCell(sim.port, 115_200, 1.0, clock, stall_timeout_s=0.2)
        cell.connect()
        assert cell.wait_until_stopped(WAIT_S)
        with pytest.raises(LoadCellStalled):
            cell.check()
        assert cell.readings == 0 and cell.malformed > 0
        cell.close()


def test_serial_unplug_is_a_fault_with_a_hint(clock):
    with _amplifier() as sim:
        cell = SerialLoadCell(sim.port, 115_200, 1.0, clock, stall_timeout_s=WAIT_S)
        got = []
        cell.connect()
        cell.subscribe(got.append)
        _wait_until(lambda: len(got) >= 5)
        sim.unplug()
        assert cell.wait_until_stopped(WAIT_S)
        with pytest.raises(LoadCellDisconnected, match="port failed") as raised:
            cell.check()
        assert isinstance(raised.value.__cause__, serial.SerialException | OSError)
        assert "plugged in" in raised.value.hint
        cell.close()


def test_serial_tare_zeroes_the_next_readings(clock):
    with _amplifier(value=lambda t: 0.75) as sim:
        cell = SerialLoadCell(sim.port, 115_200, 4.0, clock, stall_timeout_s=WAIT_S)
        got = []
        with cell:
            cell.tare(samples=10)
            assert cell.tare_units == pytest.approx(0.75)
            cell.subscribe(got.append)
            _wait_until(lambda: len(got) >= 3)
        assert [s.payload.force_n for s in got[:3]] == pytest.approx([0.0] * 3)


def test_serial_port_that_cannot_open_says_what_to_check(clock, tmp_path):
    cell = SerialLoadCell(str(tmp_path / "ttyUSB9"), 115_200, 1.0, clock)
    with pytest.raises(LoadCellError, match="cannot open the port") as raised:
        cell.connect()
    assert isinstance(raised.value, LoadCellOpenFailed) and raised.value.code == 1
    assert "plugged in" in raised.value.hint


def test_simulator_entry_point_prints_a_port_the_driver_reads(clock):
    command = [sys.executable, "-m", "rig.sim.wire.pty_loadcell"]
    command += ["--rate", "100", "--offset", "1.5"]
    with subprocess.Popen(command, stdout=subprocess.PIPE, text=True) as proc:
        try:
            ready, _, _ = select.select([proc.stdout], [], [], 20)
            assert ready, "the simulator printed no port"
            port = proc.stdout.readline().strip()
            assert os.path.exists(port)
            cell = SerialLoadCell(port, 115_200, 1.0, clock, stall_timeout_s=WAIT_S)
            got = []
            with cell:
                cell.subscribe(got.append)
                _wait_until(lambda: len(got) >= 5)
            assert all(abs(s.payload.force_n - 1.5) <= 1.0 for s in got)
        finally:
            proc.terminate()


@pytest.mark.hardware
def test_a_real_serial_amplifier_streams_readings(clock):
    port = os.environ.get("RIG_LOADCELL_PORT")
    if not port:
        pytest.skip("set RIG_LOADCELL_PORT (and RIG_LOADCELL_BAUD) to test the amplifier")
    baud = int(os.environ.get("RIG_LOADCELL_BAUD", "115200"))
    cell = SerialLoadCell(port, baud, 1.0, clock, stall_timeout_s=1.0)
    got = []
    with cell:
        cell.subscribe(got.append)
        _wait_until(lambda: len(got) >= 20, timeout_s=10)
        cell.check()
    print(cell.describe())
    assert cell.malformed <= 1  # at most a line cut by the port opening
