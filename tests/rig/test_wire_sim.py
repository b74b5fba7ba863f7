"""Every real driver against its simulator on the real transport, through `rig run`.

The fake xArm controller listens on 127.0.0.2 on an unprivileged control port, which the
wire-level rig file gives the driver: none of this needs root.
"""

import os
import time
from pathlib import Path

import numpy as np
import pytest

from acquisition import open_trial
from protocols import RunStopped, resume_session, seed_streams, start_session
from protocols.updates import PhaseChanged
from rig.config import load_rig
from rig.errors import ConfigError
from rig.factory import wire_simulators
from rig.sim import draw_specimens
from rig.sim.twins.loadcell import SimLoadCell
from rig.sim.wire.board_source import NEWTONS_PER_COUNT, SETTLE_NS, WorldSource
from rig.sim.wire.wire_rig import MAGNET_PIN, WIRE_SIM_STALL_TIMEOUT_S
from rig_suite.cli import main

# a loopback address of this process's own (the SDK's report ports are fixed), so two test
# runs on one machine never meet on a port; `--wire-sim` takes one of its own too
HOST = f"127.{(os.getpid() >> 8) % 250 + 2}.{os.getpid() % 256}.251"


def test_rig_check_and_a_pick_run_use_every_real_driver(tmp_path, capsys):
    assert main(["check", "--wire-sim"]) == 0
    out = capsys.readouterr().out
    for kind in ("xarm", "xarm_controller_gpio", "arduino", "board_adc", "opencv"):
        assert kind in out
    assert "every device answered" in out
    assert "[SDK]" not in out and "SDK_VERSION" not in out  # the SDK's chatter goes to the log
    assert out.splitlines()[0] == (
        "rig: every real driver against its simulator (--wire-sim), with the built-in "
        "simulated rig's limits"
    )

    assert (
        main(
            [
                "run",
                "--protocol",
                "pick",
                "--n",
                "1",
                "--seed",
                "5",
                "--wire-sim",
                "--headless",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert out.splitlines()[0].startswith("rig: every real driver against its simulator")
    assert "[SDK]" not in out and "SDK_VERSION" not in out
    session = next(tmp_path.iterdir())
    trial = open_trial(session / "trial-0001.mcap")
    topics = {"/board", "/loadcell", "/camera/image", "/arm/state", "/events", "/sim/truth"}
    assert set(trial.topics) == topics
    # the simulated world's truth says how the trial ended, as on the in-process rig
    assert trial.metadata["outcome"]["result"] == "successful_pick"
    truth = [m.log_time_ns for m in trial.messages("/sim/truth")]
    board_times = [m.log_time_ns for m in trial.messages("/board")]
    # on the same session clock: both streams start and end together (a wrong time base
    # would put them seconds apart; the board's clock fit and USB latency, milliseconds)
    assert abs(truth[0] - board_times[0]) < 250_000_000
    assert abs(truth[-1] - board_times[-1]) < 250_000_000
    assert trial.schemas["/camera/image"] == "foxglove.CompressedImage"
    kinds = [m.data["kind"] for m in trial.messages("/events")]
    assert "release_fired" in kinds
    board = [(m.log_time_ns, m.data) for m in trial.messages("/board")]
    rate = (len(board) - 1) / ((board[-1][0] - board[0][0]) / 1e9)
    assert rate == pytest.approx(150, rel=0.02)
    released = next(
        m.log_time_ns for m in trial.messages("/events") if m.data["kind"] == "release_fired"
    )
    force = [(t, m.data["force_n"]) for m in trial.messages("/loadcell") for t in [m.log_time_ns]]
    before = max(f for t, f in force if t < released)
    after = [f for t, f in force if t > released + 300_000_000]
    assert before > 1.0 and max(after) < 0.2  # the string went slack on release
    pose = [m.data["pose"] for m in trial.messages("/arm/state")]
    assert pose[-1][0] - pose[0][0] == pytest.approx(-180, abs=1)
    # the world follows the arm where it was when the board sampled it: its IMUs shake as
    # the in-process rig's do on the same trial (reading the arm when a sample came to be
    # handled made the speed jitter up to 120 mm/s and the shaking ten times as strong)
    assert main(["run", "--protocol", "pick", "--n", "1", "--seed", "5", "--headless"]
                + ["--out", str(tmp_path / "in-process")]) == 0  # fmt: skip
    capsys.readouterr()
    in_process = open_trial(next((tmp_path / "in-process").iterdir()) / "trial-0001.mcap")
    for imu in range(3):
        wire_shake, twin_shake = (
            np.std([m.data["accel"][imu][0] for m in t.messages("/board")])
            for t in (trial, in_process)
        )
        assert wire_shake == pytest.approx(twin_shake, rel=0.25)


def _specimens(seed, n):
    config, _ = load_rig(None)
    return config, draw_specimens(seed_streams(seed)[1], config.sim, n)


FAULTS = {
    # what is done 0.5 s into the pull, and what the aborted trial's reason names
    "board unplugged": (lambda sims: sims.board.unplug(), "went away", lambda s: s.board.replug()),
    "board stalled": (lambda sims: sims.board.stall(2500), "no frame for", lambda s: None),
    "C31 collision": (lambda sims: sims.fake.inject_collision(after_s=0.0), "31", lambda s: None),
}


@pytest.mark.parametrize("fault", list(FAULTS))
def test_a_fault_mid_pull_stops_the_arm_aborts_the_trial_and_the_session_resumes(tmp_path, fault):
    inject, reason, repair = FAULTS[fault]
    config, specimens = _specimens(8, 1)
    with wire_simulators(config, 8, specimens, host=HOST) as sims:
        prepared = start_session("slip", 1, seed=8, out=tmp_path, wire=sims)
        runner, rig = prepared.runner, prepared.rig
        injected = {}

        def inject_in_the_pull(update):
            if isinstance(update, PhaseChanged) and update.phase == "pulling" and not injected:
                injected["at"] = time.monotonic()
                inject(sims)

        runner.observers.append(inject_in_the_pull)
        rig.connect()
        try:
            with pytest.raises(Exception) as caught:
                runner.run()
        finally:
            rig.close()
            prepared.close()
        assert not isinstance(caught.value, RunStopped)
        halted = sims.fake.halted_at
        # a stall is a stall only once the watchdog has waited for it
        detection = WIRE_SIM_STALL_TIMEOUT_S if fault == "board stalled" else 0.0
        assert halted is not None and halted - injected["at"] < detection + 0.2
        aborted = [e for e in prepared.session.journal.entries() if e["kind"] == "trial_aborted"]
        assert aborted and reason in aborted[0]["reason"]
        first = sorted(prepared.session.path.glob("trial-0001*.mcap"))[0]
        outcome = open_trial(first).metadata["outcome"]
        assert outcome["status"] == "aborted"
        assert open_trial(first).topics["/board"] > 60  # the file up to the fault is intact

        repair(sims)  # the device is back: the session goes on where it stopped
        resume_session(prepared.session.path, wire=sims).run()
    finished = [e for e in prepared.session.journal.entries() if e["kind"] == "trial_finished"]
    assert [e["trial"] for e in finished] == [1]


def test_calibrate_imu_writes_the_rig_files_calibration_and_keeps_the_old_file(tmp_path, capsys):
    rig_file = tmp_path / "rig.toml"
    original = (Path(__file__).parents[2] / "rig/rigs/sim.toml").read_text()
    rig_file.write_text(original)
    calibrate = ["calibrate", "imu", "--rig", str(rig_file), "--wire-sim", "--seconds", "0.5"]
    assert main([*calibrate, "--write"]) == 0
    config, _ = load_rig(rig_file)
    gyro = config.calibration.imu.gyro_bias_counts
    assert any(abs(v) > 1 for row in gyro for v in row)  # the simulated biases were found
    backups = list(tmp_path.glob("rig.toml.*.bak"))
    assert len(backups) == 1 and backups[0].read_text() == original
    assert main([*calibrate, "--write"]) == 0  # a second calibration replaces the section
    assert rig_file.read_text().count("[calibration.imu]") == 1
    assert len(list(tmp_path.glob("rig.toml.*.bak"))) == 2  # and keeps both earlier files


def test_a_noisy_link_never_yields_a_corrupted_sample_and_the_outcome_counts_it(tmp_path):
    config, specimens = _specimens(9, 1)
    with wire_simulators(config, 9, specimens, host=HOST, corrupt=0.02, drop=0.01) as sims:
        prepared = start_session("slip", 1, seed=9, out=tmp_path, wire=sims)
        prepared.run()
        sent = {}
        for f in sims.board.log:  # the latest frame the simulator sent with each seq
            sent[f.frame.seq] = f
    trial = open_trial(prepared.session.path / "trial-0001.mcap")
    outcome = trial.metadata["outcome"]
    samples = [m.data for m in trial.messages("/board")]
    for s in samples:
        frame = sent[s["seq"]]
        assert not frame.dropped
        assert (s["ir"], s["tension"], s["tactile"]) == tuple(frame.frame.adc)
        accel = [[c / 8192 * 9.80665 for c in row[:3]] for row in frame.frame.imu]
        assert np.allclose(s["accel"], accel, atol=1e-4)
    damaged = int(outcome["device.board.crc_errors"]) + int(outcome["device.board.cobs_errors"])
    assert damaged > 0 and int(outcome["device.board.frames_lost"]) > 0
    assert int(outcome["device.board.frames_ok"]) == len(samples)


def test_simulators_that_cannot_start_leave_nothing_behind(tmp_path):
    """A fake xArm that cannot listen (the address is taken) takes the folder with it."""
    import socket

    config, specimens = _specimens(9, 1)
    sims = wire_simulators(config, 9, specimens, host=HOST)
    with socket.create_server((HOST, 30000)), pytest.raises(ConfigError, match="in use"):
        sims.__enter__()
    assert sims.fake is None and sims.board is None
    assert not sims.workdir.exists()  # a ResourceWarning would fail the test run, too


def test_a_tomato_seated_before_the_boards_first_frame_stays_on_the_magnet_until_released():
    """The runner engages the magnet just after the seat; the board's first frame may fall
    between the two, and it must not read the pin's idle level as a release."""
    config, specimens = _specimens(5, 1)
    with wire_simulators(config, 5, specimens, host=HOST) as sims:
        source, controller = sims.board.source, sims.fake.controller
        sims.operator.seat(1, True)  # the magnet's pin still low: the engage is on its way
        source(10_000_000)  # the board's first frame
        assert sims.world.grasp.anchored
        with controller.lock:
            controller.cgpio[MAGNET_PIN] = 1  # the engage arrives
        source(20_000_000)
        assert sims.world.grasp.anchored
        with controller.lock:
            controller.cgpio[MAGNET_PIN] = 0  # the release
        source(30_000_000)
        assert not sims.world.grasp.anchored
        assert sims.world.grasp.state == "successful_pick"


def test_the_pty_board_s_load_cell_reads_what_the_in_process_twin_does():
    # one world, sampled through the bridge counts the pty board sends and through the
    # in-process twin: the same force, the same noise (it was 40 counts, 0.5 mN, against
    # the twin's 20 mN, and left out the gripper's inertia)
    source = WorldSource(seed=3, loadcell=True)
    twin = SimLoadCell(source.world)
    bridge, direct = [], []
    for i in range(1, 901):
        t_ns = SETTLE_NS + i * 6_666_667
        _, _, count = source(t_ns)
        assert count is not None
        bridge.append(count * NEWTONS_PER_COUNT)
        direct.append(twin.measure(t_ns).force_n)
    assert np.std(bridge) == pytest.approx(0.02, rel=0.1)
    assert np.std(bridge) == pytest.approx(np.std(direct), rel=0.1)
    assert np.mean(bridge) == pytest.approx(np.mean(direct), abs=0.003)
