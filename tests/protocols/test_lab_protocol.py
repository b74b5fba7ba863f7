"""A lab's own protocol, from docs/protocols.md alone: installed with pip, listed, run.

The package is written from the files the page shows, built and installed with pip into
a folder of its own (no network, nothing added to the suite's environment), and the
`rig` command runs with that folder on its path, as an installed package would be.
"""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from acquisition import open_session, open_trial

DOCS = Path(__file__).parents[2] / "docs" / "protocols.md"
# "`my-lab-protocols/pyproject.toml`:" followed by a fenced block: one file of the example
_FILE = re.compile(r"^`(my-lab-protocols/[^`]+)`:\n\n```\w*\n(.*?)^```", re.M | re.S)


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> dict[str, str]:
    """The example package installed with pip; the environment that sees it."""
    root = tmp_path_factory.mktemp("lab")
    files = dict(_FILE.findall(DOCS.read_text()))
    assert set(files) == {
        "my-lab-protocols/pyproject.toml",
        "my-lab-protocols/my_lab_protocols/hold.py",
    }
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    (root / "my-lab-protocols/my_lab_protocols/__init__.py").write_text("")
    target = root / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation"]
        + ["--target", str(target), str(root / "my-lab-protocols")],
        check=True,
        capture_output=True,
        timeout=300,
    )
    return {**os.environ, "PYTHONPATH": str(target), "CI": "1", "COLUMNS": "200"}


def _rig(env, *args) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "rig_suite", *map(str, args)]
    return subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)


def test_rig_protocols_lists_the_installed_protocol_with_its_package(installed):
    done = _rig(installed, "protocols")
    assert done.returncode == 0, done.stderr
    assert "hold   pull halfway, hold 2 s under tension, then pull on" in done.stdout
    assert "my-lab-protocols 0.1.0, my_lab_protocols.hold:HOLD" in done.stdout
    assert "warning" not in done.stdout


def test_the_installed_protocol_runs_and_holds_the_arm_halfway(installed, tmp_path):
    done = _rig(
        installed, "run", "--protocol", "hold", "--n", "2", "--seed", "3", "--out", tmp_path
    )
    assert done.returncode == 0, done.stdout + done.stderr
    session = open_session(next(tmp_path.iterdir()))
    origin = session.record.protocol_origin
    assert (session.record.protocol, origin.distribution, origin.version) == (
        "hold",
        "my-lab-protocols",
        "0.1.0",
    )
    assert json.loads((session.path / "session.json").read_text())["protocol"] == "hold"
    for path in session.trial_files():
        trial = open_trial(path)
        assert trial.metadata["outcome"]["status"] == "complete"
        kinds = [m.data["kind"] for m in trial.messages("/events")]
        assert kinds[: kinds.index("pull_finished") + 1] == [
            "recording_started",
            "gripper_closed",
            "pull_started",
            "arm_stopped",
            "hold_started",
            "pull_slowed",
            "pull_finished",
        ]
        # the arm stood still for the hold, about halfway along the 180 mm pull
        poses = [(m.log_time_ns, m.data["pose"][0]) for m in trial.messages("/arm/state")]
        still = _longest_still(poses)
        assert 1.95 <= still[0] <= 2.1, still
        assert -110 <= still[1] - poses[0][1] <= -70, still
        assert poses[-1][1] - poses[0][1] == pytest.approx(-180, abs=1)  # the pull went on


def test_the_installed_protocol_runs_on_the_real_drivers_against_their_simulators(
    installed, tmp_path
):
    done = _rig(
        installed, "run", "--protocol", "hold", "--n", "1", "--seed", "4", "--wire-sim",
        "--headless", "--out", tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    (trial,) = open_session(next(tmp_path.iterdir())).trial_files()
    kinds = [m.data["kind"] for m in open_trial(trial).messages("/events")]
    assert {"arm_stopped", "hold_started", "pull_slowed", "pull_finished"} <= set(kinds)


def _longest_still(poses) -> tuple[float, float]:
    """(seconds, x) of the longest run of /arm/state samples whose x moved under 0.01 mm."""
    best, start = (0.0, 0.0), 0
    for i in range(1, len(poses)):
        if abs(poses[i][1] - poses[start][1]) > 0.01:
            start = i
        span = (poses[i][0] - poses[start][0]) / 1e9
        if span > best[0]:
            best = (span, poses[start][1])
    return best
