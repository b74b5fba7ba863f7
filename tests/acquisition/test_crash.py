"""A process killed in the middle of a trial: earlier trials intact, the current one recoverable."""

import hashlib
import json
import subprocess
import sys

from acquisition import open_session, open_trial, recover_partial
from rig_suite.cli import main

CHILD = """
import os, signal, sys
from pathlib import Path
from protocols.updates import PhaseChanged
from protocols import start_session

run = start_session("slip", 5, seed=3, out=Path(sys.argv[1]))
print(run.session.path, flush=True)

def kill_mid_trial_3(update):
    # the pull of trial 3 has just started: the closing phase is on disk
    if isinstance(update, PhaseChanged) and update.trial == 3 and update.phase == "pulling":
        os.kill(os.getpid(), signal.SIGKILL)

run.run(observers=(kill_mid_trial_3,))
"""


def test_kill_minus_9_mid_trial(tmp_path, capsys):
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(tmp_path)], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == -9, done.stderr
    session = open_session(done.stdout.strip())

    finished = [e for e in session.journal.entries() if e["kind"] == "trial_finished"]
    assert [e["trial"] for e in finished] == [1, 2]
    for entry in finished:
        path = session.path / entry["file"]
        assert hashlib.sha256(path.read_bytes()).hexdigest() == entry["sha256"]
        assert open_trial(path).metadata["outcome"]["status"] == "complete"

    partial = session.path / "trial-0003.mcap.partial"
    assert partial.exists() and not (session.path / "trial-0003.mcap").exists()
    before = partial.read_bytes()
    recovered, count = recover_partial(partial)
    assert partial.read_bytes() == before  # the crashed file is kept as it was
    trial = open_trial(recovered)
    assert trial.metadata["outcome"]["status"] == "crashed"
    assert trial.metadata["trial"]["trial"] == "3"
    assert trial.topics["/board"] > 0.5 * 150 * 0.6  # most of the closing phase survived
    kinds = [m.data["kind"] for m in trial.messages("/events")]
    assert kinds[:2] == ["recording_started", "gripper_closed"]
    assert count == sum(trial.topics.values())

    assert main(["inspect", str(session.path)]) == 1  # trials 3 to 5 have no good attempt
    out = capsys.readouterr().out
    assert "trial-0003.mcap.partial" in out and "recovered as trial-0003.recovered.mcap" in out
    assert "2 of 5 trials complete and passed QA; never started: 4, 5; to record again: 3" in out


def test_rig_recover_command_keeps_the_partial_and_journals_it(tmp_path, capsys):
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(tmp_path)], capture_output=True, text=True, timeout=120
    )
    session_path = done.stdout.strip()
    assert main(["recover", session_path]) == 0
    out = capsys.readouterr().out
    assert "recovered into trial-0003.recovered.mcap" in out
    session = open_session(session_path)
    assert (session.path / "trial-0003.mcap.partial").exists()
    last = session.journal.entries()[-1]
    assert last["kind"] == "trial_recovered" and last["messages"] > 0
    assert main(["recover", session_path]) == 0  # a second run changes nothing
    assert "already recovered" in capsys.readouterr().out
    json.loads((session.path / "session.json").read_text())
