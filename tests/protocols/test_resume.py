"""`rig run --resume SESSION`: the same schedule, from the first trial not completed."""

import hashlib
import json
import subprocess
import sys

import pytest

from acquisition import open_session, open_trial
from protocols import RunStopped, start_session
from protocols.updates import PhaseChanged
from rig_suite.cli import main
from tests.conftest import record_session

CHILD = """
import os, signal, sys
from pathlib import Path
from protocols.updates import PhaseChanged
from protocols import start_session

run = start_session("pick", 5, seed=7, out=Path(sys.argv[1]))
print(run.session.path, flush=True)

def kill_mid_trial_3(update):
    if isinstance(update, PhaseChanged) and update.trial == 3 and update.phase == "pulling":
        os.kill(os.getpid(), signal.SIGKILL)

run.run(observers=(kill_mid_trial_3,))
"""


def _tree(path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(path.iterdir())}


def _killed_in_trial_3(tmp_path):
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(tmp_path)], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == -9, done.stderr
    return open_session(done.stdout.strip())


def test_kill_minus_9_in_trial_3_of_5_then_resume_ends_with_5_good_trials(
    tmp_path, capsys, pick_session
):
    session = _killed_in_trial_3(tmp_path / "killed")
    before = _tree(session.path)
    assert "trial-0003.mcap.partial" in before and "trial-0003.mcap" not in before

    assert main(["run", "--resume", str(session.path)]) == 0
    out = capsys.readouterr().out
    assert "trial-0003.mcap.partial: crashed mid-trial" in out
    assert "trial 3, 4, 5 of 5 still to run" in out

    after = _tree(session.path)
    assert {k: after[k] for k in before if k != "journal.jsonl"} == {
        k: v for k, v in before.items() if k != "journal.jsonl"
    }  # nothing overwritten or deleted; the journal only grows
    journal = session.journal.entries()
    finished = {e["file"]: e for e in journal if e["kind"] == "trial_finished"}
    for name in ("trial-0001.mcap", "trial-0002.mcap"):  # untouched: the journal's hash
        assert after[name] == finished[name]["sha256"]
    recovered = next(e for e in journal if e["kind"] == "trial_recovered")
    assert recovered["status"] == "crashed" and recovered["trial"] == 3
    crashed = open_trial(session.path / "trial-0003.recovered.mcap")
    assert crashed.metadata["outcome"]["status"] == "crashed"

    names = [f.name for f in session.trial_files()]
    assert names == [
        "trial-0001.mcap",
        "trial-0002.mcap",
        "trial-0003.r2.mcap",
        "trial-0004.mcap",
        "trial-0005.mcap",
    ]
    for f in session.trial_files():
        outcome = open_trial(f).metadata["outcome"]
        assert outcome["status"] == "complete" and outcome["qa"] in ("pass", "")
        assert after[f.name] == finished[f.name]["sha256"]
    rerun = open_trial(session.path / "trial-0003.r2.mcap").metadata["trial"]
    assert rerun["supersedes"] == "trial-0003.recovered.mcap" and rerun["attempt"] == "2"
    assert rerun["dy_mm"] == crashed.metadata["trial"]["dy_mm"]  # the same schedule
    kinds = [e["kind"] for e in journal]
    assert kinds.index("session_resumed") < kinds.index(
        "trial_finished", kinds.index("session_resumed")
    )
    assert kinds[-1] == "session_finished"

    # the re-run is the trial the schedule drew: the same outcome as an unbroken session
    # (conftest's pick_session: the same protocol, n and seed)
    expected = open_trial(pick_session.session.trial_files()[2]).metadata["outcome"]["result"]
    assert open_trial(session.path / "trial-0003.r2.mcap").metadata["outcome"]["result"] == expected

    # the resumed run's session clock goes on after everything recorded before it
    def stats(name):
        return open_trial(session.path / name).summary.statistics

    before_resume = max(
        stats(n).message_end_time
        for n in ("trial-0001.mcap", "trial-0002.mcap", "trial-0003.recovered.mcap")
    )
    new = [stats(n) for n in ("trial-0003.r2.mcap", "trial-0004.mcap", "trial-0005.mcap")]
    assert min(s.message_start_time for s in new) > before_resume
    resumed = next(e for e in journal if e["kind"] == "session_resumed")
    assert before_resume + 1e9 <= resumed["clock_start_ns"] <= before_resume + 2e9
    assert resumed["clock_start_ns"] <= new[0].message_start_time

    capsys.readouterr()
    assert main(["inspect", str(session.path)]) == 0
    shown = capsys.readouterr().out
    assert "5 of 5 trials complete and passed QA" in shown
    assert "trial-0003.mcap.partial: crashed mid-trial, kept untouched; recovered as" in shown


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished one-trial session; the tests that share it only read it."""
    return record_session(tmp_path_factory.mktemp("finished"), "slip", 1, 5)


def test_resuming_a_finished_session_changes_nothing(finished, capsys):
    prepared = finished
    before = _tree(prepared.session.path)
    assert main(["run", "--resume", str(prepared.session.path)]) == 0
    assert "nothing to resume: all 1 trials" in capsys.readouterr().out
    assert _tree(prepared.session.path) == before


def test_a_stopped_session_resumes_at_the_stopped_trial(tmp_path, capsys):
    prepared = start_session("slip", 2, seed=6, out=tmp_path)
    runner = prepared.runner

    def stop_in_trial_2(update):
        if isinstance(update, PhaseChanged) and update.trial == 2 and update.phase == "pulling":
            runner.request_stop("operator pressed stop")

    with pytest.raises(RunStopped):
        prepared.run(observers=(stop_in_trial_2,))

    assert main(["run", "--resume", str(prepared.session.path)]) == 0
    assert "trial 2 of 2 still to run" in capsys.readouterr().out
    session = prepared.session
    assert [f.name for f in session.trial_files()] == ["trial-0001.mcap", "trial-0002.r2.mcap"]
    assert session.superseded_files() == [session.path / "trial-0002.mcap"]
    old = open_trial(session.path / "trial-0002.mcap").metadata["outcome"]
    assert old["status"] == "aborted" and old["reason"] == "operator pressed stop"


def test_resume_refuses_options_that_would_change_the_session(finished, capsys):
    prepared = finished
    args = ["run", "--resume", str(prepared.session.path), "--protocol", "pick", "--seed", "2"]
    assert main(args) == 2
    assert "drop --protocol, --seed" in capsys.readouterr().out


def test_a_session_in_use_is_not_resumed_twice(finished, capsys):
    prepared = finished
    with prepared.session.locked():
        assert main(["run", "--resume", str(prepared.session.path)]) == 2
    assert "is in use by another `rig run`" in capsys.readouterr().out


def test_a_schedule_that_plans_differently_is_not_resumed(tmp_path, capsys):
    prepared = record_session(tmp_path, "slip", 1, 5)
    record = json.loads((prepared.session.path / "session.json").read_text())
    record["schedule"][0]["duration_s"] += 1.0  # as if another planner had drawn it
    (prepared.session.path / "session.json").write_text(json.dumps(record))
    assert main(["run", "--resume", str(prepared.session.path)]) == 2
    assert "plans differently here than when it was recorded" in capsys.readouterr().out


def test_run_without_protocol_says_what_is_needed(tmp_path, capsys):
    assert main(["run", "--n", "2", "--out", str(tmp_path)]) == 2
    assert "--protocol and --n are needed" in capsys.readouterr().out
