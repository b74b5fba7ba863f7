"""Faults on every exit path: the arm stops, outputs go safe, the journal says why."""

import errno
import os
import select
import signal
import subprocess
import sys
import time

import pytest

import acquisition.recorder as recorder_module
import protocols.sessions as sessions_module
from acquisition import open_session, open_trial
from protocols import (
    PersonAtConsole,
    RunFault,
    SimulatedOperator,
    TrialRunner,
    get_protocol,
    start_session,
)
from protocols.updates import Question
from rig.config import load_rig
from rig.errors import DeviceError
from rig.factory import build_rig
from rig_suite.cli import main

FAIL_AT_NS = 2_000_000_000  # mid-pull of trial 1: the pull starts at 0.6 s


class FakeBrokenStream:
    """Wraps a simulated stream and breaks it at `fail_at_ns`, as a real device can break.

    `fault`: its reader thread stores an error and stops, `check()` re-raises it;
    `stall`: it stops publishing and says nothing; `raise`: the publishing thread raises;
    `thin`: every other sample is lost (the rate halves).
    """

    def __init__(self, inner, mode: str, fail_at_ns: int = FAIL_AT_NS) -> None:
        self._inner, self.mode, self.fail_at_ns = inner, mode, fail_at_ns
        self.error: DeviceError | None = None

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def subscribe(self, callback):
        seen = [0]  # per subscriber: each of them loses the same samples

        def forward(sample):
            if self.mode == "thin":
                seen[0] += 1
                if seen[0] % 2:
                    callback(sample)
                return
            if sample.publish_time_ns < self.fail_at_ns:
                callback(sample)
            elif self.mode == "raise":
                raise RuntimeError("simulated driver bug: frame index out of range")
            elif self.mode == "fault" and self.error is None:
                self.error = DeviceError(
                    self._inner.name, 5, "serial read failed: device disconnected", "replug it"
                )

        return self._inner.subscribe(forward)

    def check(self) -> None:
        if self.error is not None:
            raise self.error


def break_device(rig, attr: str, mode: str, **kw) -> FakeBrokenStream:
    inner = getattr(rig, attr)
    fake = FakeBrokenStream(inner, mode, **kw)
    setattr(rig, attr, fake)  # Rig.streams is made from the device fields
    return fake


def _prepared(tmp_path, protocol="slip", n=2, seed=1):
    return start_session(protocol, n, seed=seed, out=tmp_path)


def _runner(prepared, interactive=False):
    """A runner built after the devices were swapped, so its health check sees them."""
    protocol = get_protocol(prepared.session.record.protocol)
    person = prepared.rig.person
    operator = PersonAtConsole(stand_in=person) if interactive else SimulatedOperator(person)
    return TrialRunner(prepared.rig, protocol, prepared.schedule, prepared.session, operator)


def _assert_safe_and_journalled(prepared, reason_part: str):
    rig, session = prepared.rig, prepared.session
    assert not rig.arm.is_moving
    assert not rig.valve.engaged and rig.magnet.engaged  # sim.toml's safe states
    entries = session.journal.entries()
    assert [e["kind"] for e in entries[-2:]] == ["trial_aborted", "session_stopped"]
    aborted, stopped = entries[-2:]
    assert aborted["fault"] is True and reason_part in aborted["reason"]
    assert reason_part in stopped["reason"] and stopped["safe_stop_problems"] == []
    assert stopped["resume"] == f"rig run --resume {session.path}"
    return aborted, stopped


def test_a_device_fault_aborts_the_trial_and_the_recording_is_finished(tmp_path):
    prepared = _prepared(tmp_path)
    break_device(prepared.rig, "board", "fault")
    runner = _runner(prepared)
    prepared.rig.connect()
    try:
        with pytest.raises(RunFault, match="serial read failed"):
            runner.run()
        aborted, _ = _assert_safe_and_journalled(prepared, "simulated sensor board: error 5")
    finally:
        prepared.rig.close()
        prepared.close()
    trial = open_trial(prepared.session.path / aborted["file"])  # finished, not a partial
    outcome = trial.metadata["outcome"]
    assert outcome["status"] == "aborted" and "device disconnected" in outcome["reason"]
    kinds = [m.data["kind"] for m in trial.messages("/events")]
    assert "pull_started" in kinds and "pull_finished" not in kinds
    assert kinds[-1] == "trial_aborted"


def test_a_device_that_stops_streaming_stops_the_run(tmp_path):
    prepared = _prepared(tmp_path)
    break_device(prepared.rig, "loadcell", "stall")
    runner = _runner(prepared)
    prepared.rig.connect()
    try:
        with pytest.raises(RunFault, match="stopped streaming"):
            runner.run()
        aborted, _ = _assert_safe_and_journalled(prepared, "no /loadcell sample for 1.0")
    finally:
        prepared.rig.close()
        prepared.close()
    trial = open_trial(prepared.session.path / aborted["file"])
    abort_ns = next(
        m.log_time_ns for m in trial.messages("/events") if m.data["kind"] == "trial_aborted"
    )
    timeout_ns = int(prepared.rig.config.qa.stall_timeout_s * 1e9)
    # the last sample came just before FAIL_AT_NS; the watchdog looks every 10 ms tick
    assert FAIL_AT_NS + timeout_ns - 10_000_000 <= abort_ns <= FAIL_AT_NS + timeout_ns + 20_000_000


def test_an_exception_in_a_device_thread_exits_with_how_to_resume(tmp_path, monkeypatch, capsys):
    def broken_rig(config, *args, **kwargs):
        rig = build_rig(config, *args, **kwargs)
        break_device(rig, "camera", "raise")
        return rig

    monkeypatch.setattr(sessions_module, "build_rig", broken_rig)
    code = main(["run", "--protocol", "pick", "--n", "2", "--seed", "3", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 1, out
    assert "fault:" in out and "RuntimeError: simulated driver bug" in out
    assert "this is a bug" in out
    session = open_session(next(tmp_path.iterdir()))
    assert f"To go on: rig run --resume {session.path}" in out.replace("\n", "")
    stopped = session.journal.entries()[-1]
    assert stopped["kind"] == "session_stopped" and "Traceback" in stopped["traceback"]


class FakeFullDisk:
    """A trial file on a disk that fills up after `room` bytes: then ENOSPC, as the OS says."""

    def __init__(self, file, room: int) -> None:
        self._file, self._room = file, room

    def __getattr__(self, name):
        return getattr(self._file, name)

    def write(self, data) -> int:
        if len(data) > self._room:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._room -= len(data)
        return self._file.write(data)


def test_a_full_disk_stops_the_run_keeps_the_partial_and_resume_recovers_it(
    tmp_path, monkeypatch, capsys
):
    real_open = open
    monkeypatch.setattr(
        recorder_module,
        "open",
        lambda path, mode: FakeFullDisk(real_open(path, mode), 150_000),
        raising=False,
    )
    prepared = _prepared(tmp_path, "pick", n=2, seed=2)
    prepared.rig.connect()
    try:
        with pytest.raises(RunFault, match="No space left on device"):
            prepared.runner.run()
        aborted, stopped = _assert_safe_and_journalled(prepared, "No space left on device")
    finally:
        prepared.rig.close()
        prepared.close()
    session = prepared.session
    assert aborted["file"] == "trial-0001.mcap.partial" and aborted["sha256"] == ""
    assert (session.path / "trial-0001.mcap.partial").exists()
    assert not (session.path / "trial-0001.mcap").exists()

    monkeypatch.undo()  # space freed: resume
    capsys.readouterr()
    assert main(["run", "--resume", str(session.path)]) == 0
    assert "trial-0001.mcap.partial: crashed mid-trial" in capsys.readouterr().out
    assert (session.path / "trial-0001.mcap.partial").exists()  # kept
    crashed = open_trial(session.path / "trial-0001.recovered.mcap").metadata["outcome"]
    assert crashed["status"] == "crashed"
    assert [f.name for f in session.trial_files()] == ["trial-0001.r2.mcap", "trial-0002.mcap"]


def test_a_trial_that_fails_the_quality_gate_is_marked_and_offered_again(
    tmp_path, monkeypatch, capsys
):
    def thin_rig(config, *args, **kwargs):
        rig = build_rig(config, *args, **kwargs)
        break_device(rig, "loadcell", "thin")
        return rig

    monkeypatch.setattr(sessions_module, "build_rig", thin_rig)
    assert (
        main(["run", "--protocol", "slip", "--n", "1", "--seed", "4", "--out", str(tmp_path)]) == 0
    )
    out = capsys.readouterr().out.replace("\n", "")
    session = open_session(next(tmp_path.iterdir()))
    assert (
        f"trial 1 failed the quality gate; `rig run --resume {session.path}` runs it again" in out
    )
    outcome = open_trial(session.trial_files()[0]).metadata["outcome"]
    assert outcome["status"] == "complete" and outcome["qa"] == "fail"
    assert outcome["qa_reason"].startswith("/loadcell at 75.0 Hz, below 145.5")
    entries = session.journal.entries()
    finished = next(e for e in entries if e["kind"] == "trial_finished")
    assert finished["qa"] == "fail" and "/loadcell" in finished["qa_reason"]
    assert any(e["kind"] == "rerun_offered" for e in entries)


def test_at_the_console_a_failed_quality_gate_asks_and_a_re_run_is_a_new_file(tmp_path):
    prepared = _prepared(tmp_path, "slip", n=1, seed=4)
    break_device(prepared.rig, "loadcell", "thin")
    runner = _runner(prepared, interactive=True)
    answers = iter(["rerun", "next"])
    asked = []

    def operator(update):  # the person at the console, answering each question
        if isinstance(update, Question):
            asked.append(update)
            runner.answer(next(answers))

    runner.observers.append(operator)
    prepared.rig.connect()
    try:
        results = runner.run()
    finally:
        prepared.rig.close()
        prepared.close()
    assert [q.kind for q in asked] == ["qa_review", "qa_review"]
    assert "QA failed: /loadcell" in asked[0].reason
    assert [(r.file, r.qa) for r in results] == [
        ("trial-0001.mcap", "fail"),
        ("trial-0001.r2.mcap", "fail"),
    ]
    decisions = [
        e["choice"] for e in prepared.session.journal.entries() if e["kind"] == "operator_decision"
    ]
    assert decisions == ["rerun", "next"]


def _run_cli_until_pulling(tmp_path, *extra):
    """Start `rig run --headless` piped, and return once it writes that trial 1 is pulling."""
    cmd = [sys.executable, "-m", "rig_suite", "run", "--protocol", "slip", "--n", "3"]
    cmd += ["--seed", "1"]
    proc = subprocess.Popen(
        [*cmd, "--realtime", *extra, "--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "COLUMNS": "200"},
    )
    # read the pipe's bytes ourselves: communicate() later reads the same descriptor, and
    # a text wrapper's buffer would hide from it what this loop had read ahead
    fd, printed = proc.stdout.fileno(), b""
    deadline = time.monotonic() + 60
    while b"trial 1/3: pulling\n" not in printed:  # bounded: the deadline, or the run ending
        ready, _, _ = select.select([fd], [], [], max(0.0, deadline - time.monotonic()))
        chunk = os.read(fd, 4096) if ready else b""
        assert chunk, f"the run never said it was pulling; it printed {printed.decode()!r}"
        printed += chunk
    return proc, printed.decode()


@pytest.mark.parametrize(("signum", "reason"), [(signal.SIGINT, "Ctrl-C")])  # SIGTERM: test_stop
def test_ctrl_c_during_a_pull_stops_the_arm_and_journals_why(tmp_path, signum, reason):
    proc, printed = _run_cli_until_pulling(tmp_path, "--headless")
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=30)
    out = printed + out
    assert proc.returncode == 130, err
    assert f"stopped: {reason}; the arm is stopped" in out
    (session_dir,) = tmp_path.iterdir()
    session = open_session(session_dir)
    assert f"To go on: rig run --resume {session.path}" in out.replace("\n", "")
    aborted, stopped = session.journal.entries()[-2:]
    assert stopped["kind"] == "session_stopped" and stopped["reason"] == reason
    assert stopped["safe_stop_problems"] == []
    assert aborted["kind"] == "trial_aborted" and aborted["reason"] == reason
    kinds = [m.data["kind"] for m in open_trial(session.path / aborted["file"]).messages("/events")]
    assert "pull_started" in kinds and "pull_finished" not in kinds  # it was mid-pull


# --- the real xArm driver on the loopback fake controller ---------------------------


class FakeSilentStream:
    """A stream this test does without (the fake controller has no sensors): it never publishes."""

    features = ()
    rate_hz = 150.0

    def __init__(self, topic: str, message_type: type) -> None:
        self.topic, self.message_type, self.name = topic, message_type, f"silent {topic}"

    def connect(self) -> None: ...

    def close(self) -> None: ...

    def check(self) -> None: ...

    def stats(self) -> dict[str, int]:
        return {}

    def describe(self) -> str:
        return self.name

    def subscribe(self, callback):
        return lambda: None


def _xarm_run(tmp_path, host: str):
    from pathlib import Path

    from acquisition import SessionRecord, create_session
    from protocols import SessionRun, Unattended, build_schedule
    from rig.assembly import Rig
    from rig.clock import MonotonicClock
    from rig.safety import motion_check
    from rig.samples import BoardReading, CameraFrame, ForceReading
    from rig.sim.wire.fake_xarm import FakeXArm
    from rig.xarm import XArm, XArmOutput

    config, _ = load_rig(Path(__file__).parents[2] / "rigs" / "lab.toml")
    # the silent sensor streams must not trip the stall watchdog before the signal comes
    config = config.model_copy(update={"qa": config.qa.model_copy(update={"stall_timeout_s": 60})})
    fake = FakeXArm(host).start()
    clock = MonotonicClock()
    arm = XArm(
        host,
        motion_check(config.workspace.to_workspace()),
        clock,
        config.motion.home.to_pose(),
        control_port=fake.control_port,  # unprivileged: no root needed
    )
    outputs = config.outputs
    rig = Rig(
        config=config,
        arm=arm,
        valve=XArmOutput(arm, outputs.valve.kind, outputs.valve.pin, name="gripper valve"),
        magnet=XArmOutput(arm, outputs.magnet.kind, outputs.magnet.pin, name="release magnet"),
        board=FakeSilentStream("/board", BoardReading),
        loadcell=FakeSilentStream("/loadcell", ForceReading),
        camera=FakeSilentStream("/camera/image", CameraFrame),
        clock=clock,
    )
    schedule = build_schedule(config, "slip", 2, 9)
    record = SessionRecord(
        protocol="slip",
        seed=9,
        n=2,
        rig_source="lab.toml",
        rig_text="",
        rig=config.model_dump(mode="json"),
        simulated=False,
        schedule=schedule.as_record(),
    )
    session = create_session(tmp_path, record)
    # nobody seats a tomato on the fake controller: no seat prompt
    runner = TrialRunner(rig, get_protocol("slip"), schedule, session, Unattended())
    return fake, SessionRun(rig, runner, session, schedule)


@pytest.mark.parametrize(
    ("signum", "reason"), [(signal.SIGINT, "Ctrl-C"), (signal.SIGTERM, "SIGTERM")]
)
def test_ctrl_c_and_sigterm_stop_the_xarm_on_the_fake_controller(tmp_path, capsys, signum, reason):
    import socket
    import threading

    from rich.console import Console

    from protocols.commands.execute import execute

    host = "127.0.0.91" if signum == signal.SIGINT else "127.0.0.92"
    before = socket.getdefaulttimeout()
    fake, prepared = _xarm_run(tmp_path, host)
    runner = prepared.runner
    sent = {}

    def signal_mid_pull():
        deadline = time.monotonic() + 30
        while not (runner.phase == "pulling" and fake.state == 1 and fake.speed > 5):
            if time.monotonic() > deadline:
                return
            time.sleep(0.005)
        sent["at"] = time.monotonic()
        os.kill(os.getpid(), signum)  # delivered to the main thread, as a real one is

    threading.Thread(target=signal_mid_pull, daemon=True).start()
    try:
        code = execute(prepared, Console(), interactive=False)
    finally:
        socket.setdefaulttimeout(before)  # the SDK sets a process-wide timeout
        halted_at, state, outputs = fake.halted_at, fake.state, fake.cgpio_outputs
        fake.stop()
    assert "at" in sent, "the pull never started on the fake controller"
    assert code == 130
    assert state == 4 and halted_at is not None and halted_at - sent["at"] < 0.2
    valve, magnet = prepared.rig.config.outputs.valve, prepared.rig.config.outputs.magnet
    assert (outputs[valve.pin], outputs[magnet.pin]) == (0, 1)  # released, engaged: lab.toml
    aborted, stopped = prepared.session.journal.entries()[-2:]
    assert (aborted["kind"], aborted["reason"]) == ("trial_aborted", reason)
    assert (stopped["kind"], stopped["reason"]) == ("session_stopped", reason)
    assert stopped["safe_stop_problems"] == []
    assert f"stopped: {reason}" in capsys.readouterr().out
