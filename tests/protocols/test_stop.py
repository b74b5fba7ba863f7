"""Every exit path stops the arm, puts the outputs in their safe states and says why."""

import os
import signal
import subprocess
import sys
import time

import pytest

from acquisition import open_session, open_trial
from protocols import RunStopped, start_session
from protocols.updates import PhaseChanged


def test_stop_mid_pull_aborts_the_trial_and_leaves_the_rig_safe(tmp_path):
    prepared = start_session("pick", 3, seed=4, out=tmp_path)
    runner, rig = prepared.runner, prepared.rig

    def stop_in_trial_2(update):
        if isinstance(update, PhaseChanged) and update.trial == 2 and update.phase == "pulling":
            runner.request_stop("operator pressed stop")

    runner.observers.append(stop_in_trial_2)
    rig.connect()
    with pytest.raises(RunStopped, match="operator pressed stop"):
        runner.run()
    assert not rig.arm.is_moving
    assert not rig.valve.engaged and rig.magnet.engaged
    session = prepared.session
    files = session.trial_files()
    assert [f.name for f in files] == ["trial-0001.mcap", "trial-0002.mcap"]
    aborted = open_trial(files[1])
    assert aborted.metadata["outcome"]["status"] == "aborted"
    assert aborted.metadata["outcome"]["reason"] == "operator pressed stop"
    kinds = [e["kind"] for e in session.journal.entries()]
    assert kinds[-2:] == ["trial_aborted", "session_stopped"]
    assert session.journal.entries()[-1]["reason"] == "operator pressed stop"
    rig.close()
    prepared.close()


def test_sigterm_during_a_realtime_pull_stops_and_journals_why(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "rig_suite",
        "run",
        "--protocol",
        "slip",
        "--n",
        "3",
        "--seed",
        "1",
        "--realtime",
        "--out",
        str(tmp_path),
    ]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "COLUMNS": "200"},
    )
    deadline = time.monotonic() + 60
    journal = None
    while time.monotonic() < deadline:  # wait (bounded) for the first trial to start
        found = list(tmp_path.glob("*/journal.jsonl"))
        if found and "trial_started" in found[0].read_text():
            journal = found[0]
            break
        time.sleep(0.05)
    assert journal is not None, "the run never started a trial"
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "stopped: SIGTERM" in out
    assert f"To go on: rig run --resume {journal.parent}" in out.replace("\n", "")
    session = open_session(journal.parent)
    last = session.journal.entries()[-1]
    assert last["kind"] == "session_stopped" and last["reason"] == "SIGTERM"
    assert open_trial(session.trial_files()[0]).metadata["outcome"]["status"] == "aborted"
