"""A session recorded before this suite's typed session.json still opens, resumes and builds."""

import hashlib
import json
import shutil
from pathlib import Path

import pytest

from acquisition import open_session, open_trial
from rig_suite.cli import main

LEGACY = Path(__file__).parents[1] / "data" / "legacy-slip-session"


@pytest.fixture
def legacy(tmp_path) -> Path:
    """A copy of the legacy session: the tests change it; the original stays as recorded."""
    return Path(shutil.copytree(LEGACY, tmp_path / LEGACY.name))


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_a_session_json_without_a_schema_version_opens_as_schema_1(legacy):
    assert "schema_version" not in json.loads((legacy / "session.json").read_text())
    record = open_session(legacy).record
    assert (record.schema_version, record.protocol, record.seed, record.n) == (1, "slip", 11, 2)
    assert record.protocol_origin is None  # recorded before protocols came from entry points
    assert record.git_commit.startswith("84a178f")


def test_it_resumes_with_the_trial_it_never_ran_and_keeps_the_one_it_did(legacy, capsys):
    first = legacy / "trial-0001.mcap"
    before = _sha(first)
    journal = (legacy / "journal.jsonl").read_text()
    session_json = (legacy / "session.json").read_bytes()

    assert main(["run", "--resume", str(legacy), "--headless"]) == 0
    out = capsys.readouterr().out
    assert "trial 2 of 2 still to run (seed 11)" in out
    session = open_session(legacy)
    assert [f.name for f in session.trial_files()] == ["trial-0001.mcap", "trial-0002.mcap"]
    assert _sha(first) == before and (legacy / "session.json").read_bytes() == session_json
    assert (legacy / "journal.jsonl").read_text().startswith(journal)  # appended to, only
    new = open_trial(legacy / "trial-0002.mcap")
    assert new.metadata["outcome"]["status"] == "complete"
    assert new.metadata["trial"]["session_uid"] == session.record.uid
    # the resumed trial is the one session.json planned: its drawn pull and its specimen
    planned = session.record.schedule[1]
    assert float(new.metadata["trial"]["speed_mm_s"]) == pytest.approx(planned.pull["speed_mm_s"])
    assert float(new.metadata["trial"]["specimen.mass_g"]) == planned.specimen["mass_g"]


def test_its_trials_are_labelled_and_built_into_a_dataset(legacy, tmp_path, capsys):
    assert main(["run", "--resume", str(legacy), "--headless"]) == 0
    assert main(["label", str(legacy)]) == 0
    out = tmp_path / "ds"
    assert (
        main(["dataset", "build", str(legacy), "--out", str(out), "--fractions", "1", "0", "0"])
        == 0
    )
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["splits"]["train"]["trials"] == 2
    assert sorted(Path(s["file"]).name for s in manifest["sources"]) == [
        "trial-0001.mcap",
        "trial-0002.mcap",
    ]
