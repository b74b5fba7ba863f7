"""The session journal and session folders: append-only, never reused, never overwritten."""

import json
import re
from datetime import UTC, datetime

import pytest

import acquisition.session as session_module
from acquisition import Journal, SessionRecord, create_session, open_session
from rig.errors import ConfigError

FROZEN = datetime(2024, 5, 1, 12, 30, 45, 123456, tzinfo=UTC)


class FrozenClock(datetime):
    """Every call to now() is the same instant: sessions created within one second."""

    @classmethod
    def now(cls, tz=None):
        return FROZEN if tz is not None else FROZEN.replace(tzinfo=None)


# --- journal -------------------------------------------------------------------------


def test_each_append_writes_one_json_line(tmp_path):
    journal = Journal(tmp_path / "journal.jsonl")
    first = journal.append("trial_started", trial=1)
    second = journal.append("trial_finished", trial=1, sha256="ab" * 32, label="slip")

    lines = journal.path.read_text().splitlines(keepends=True)
    assert len(lines) == 2
    assert all(line.endswith("\n") for line in lines)
    assert [json.loads(line) for line in lines] == [first, second]
    assert first["kind"] == "trial_started" and first["trial"] == 1
    assert second["label"] == "slip"
    assert journal.entries() == [first, second]


def test_entries_carry_a_utc_time(tmp_path):
    journal = Journal(tmp_path / "journal.jsonl")
    before = datetime.now(UTC).replace(microsecond=0)
    entry = journal.append("fault", detail="C31 collision")
    after = datetime.now(UTC)

    stamp = datetime.fromisoformat(entry["time"])
    assert stamp.utcoffset().total_seconds() == 0
    assert before <= stamp <= after
    assert list(entry) == ["time", "kind", "detail"]


def test_appends_accumulate_across_journal_objects(tmp_path):
    path = tmp_path / "journal.jsonl"
    Journal(path).append("session_started")
    Journal(path).append("session_finished", trials=3)
    assert [e["kind"] for e in Journal(path).entries()] == ["session_started", "session_finished"]


def test_a_missing_journal_has_no_entries(tmp_path):
    assert Journal(tmp_path / "journal.jsonl").entries() == []


def test_a_torn_last_line_is_skipped(tmp_path):
    journal = Journal(tmp_path / "journal.jsonl")
    journal.append("trial_started", trial=1)
    journal.append("trial_finished", trial=1)
    with open(journal.path, "a") as f:
        f.write('{"time": "2024-05-01T12:00:00.000+00:00", "kind": "tri')  # a crash mid-write

    assert [e["kind"] for e in journal.entries()] == ["trial_started", "trial_finished"]


def test_an_entry_appended_after_a_torn_line_is_kept(tmp_path):
    journal = Journal(tmp_path / "journal.jsonl")
    journal.append("trial_started", trial=1)
    with open(journal.path, "a") as f:
        f.write('{"time": "2024-05-01T12:00:00.000+00:00", "kind": "tri')
    recovered = journal.append("trial_recovered", partial="trial-0001.mcap.partial")

    assert [e["kind"] for e in journal.entries()] == ["trial_started", "trial_recovered"]
    assert journal.entries()[-1] == recovered


# --- sessions ------------------------------------------------------------------------


def _record(protocol: str = "slip", **fields) -> SessionRecord:
    """A start record with the fields a test does not care about filled in."""
    base = dict(
        protocol=protocol,
        seed=0,
        n=1,
        rig_source="test",
        rig_text="",
        rig={},
        simulated=True,
        schedule=[],
    )
    return SessionRecord(**{**base, **fields})


def test_create_session_makes_a_utc_protocol_folder_with_session_json(tmp_path):
    before = datetime.now(UTC).replace(microsecond=0)
    session = create_session(tmp_path / "sessions", _record("slip", seed=7, n=5))
    after = datetime.now(UTC)

    assert session.path.parent == tmp_path / "sessions"
    match = re.fullmatch(r"(\d{8}T\d{6}Z)_slip", session.path.name)
    assert match, session.path.name
    stamp = datetime.strptime(match[1], "%Y%m%dT%H%M%SZ").replace(tzinfo=UTC)
    assert before <= stamp <= after

    on_disk = json.loads((session.path / "session.json").read_text())
    assert on_disk == session.record.model_dump(mode="json")
    assert on_disk["schema_version"] == 1
    assert on_disk["protocol"] == "slip"
    assert (on_disk["seed"], on_disk["n"]) == (7, 5)
    assert re.fullmatch(r"[0-9a-f-]{36}", on_disk["uid"])
    assert datetime.fromisoformat(on_disk["created"]).utcoffset().total_seconds() == 0


def test_sessions_created_in_the_same_second_get_distinct_folders(tmp_path, monkeypatch):
    monkeypatch.setattr(session_module, "datetime", FrozenClock)
    sessions = [create_session(tmp_path, _record("slip", n=i)) for i in range(1, 4)]

    assert [s.path.name for s in sessions] == [
        "20240501T123045Z_slip",
        "20240501T123045Z_slip-2",
        "20240501T123045Z_slip-3",
    ]
    # each keeps its own start record, none overwritten
    assert [open_session(s.path).record.n for s in sessions] == [1, 2, 3]
    assert len({s.record.uid for s in sessions}) == 3


def test_an_existing_folder_is_never_reused(tmp_path, monkeypatch):
    monkeypatch.setattr(session_module, "datetime", FrozenClock)
    taken = tmp_path / "20240501T123045Z_pick"
    taken.mkdir()
    (taken / "notes.txt").write_text("someone else's")

    session = create_session(tmp_path, _record("pick"))

    assert session.path.name == "20240501T123045Z_pick-2"
    assert sorted(p.name for p in taken.iterdir()) == ["notes.txt"]
    assert (taken / "notes.txt").read_text() == "someone else's"


def test_sessions_of_different_protocols_in_the_same_second_do_not_collide(tmp_path, monkeypatch):
    monkeypatch.setattr(session_module, "datetime", FrozenClock)
    slip = create_session(tmp_path, _record("slip"))
    pick = create_session(tmp_path, _record("pick"))
    assert (slip.path.name, pick.path.name) == ("20240501T123045Z_slip", "20240501T123045Z_pick")


def test_out_that_is_itself_a_session_is_refused(tmp_path):
    session = create_session(tmp_path, _record("slip"))
    with pytest.raises(ConfigError, match="is itself a session") as caught:
        create_session(session.path, _record("slip"))
    assert "its parent" in str(caught.value) and "--out" not in str(caught.value)
    assert [p.name for p in session.path.iterdir()] == ["session.json"]


def test_out_that_is_a_file_is_refused(tmp_path):
    out = tmp_path / "sessions"
    out.write_text("not a folder")
    with pytest.raises(ConfigError, match="is a file, not a folder"):
        create_session(out, _record("slip"))
    assert out.read_text() == "not a folder"


def test_a_session_is_opened_with_its_record_journal_and_trials(tmp_path):
    created = create_session(tmp_path, _record("pick", seed=3))
    created.journal.append("session_started")
    for index in (2, 1):
        created.trial_path(index).write_bytes(b"")
    (created.path / "trial-0003.mcap.partial").write_bytes(b"")

    session = open_session(created.path)

    assert session.record == created.record
    assert [e["kind"] for e in session.journal.entries()] == ["session_started"]
    assert session.trial_path(12).name == "trial-0012.mcap"
    assert [p.name for p in session.trial_files()] == ["trial-0001.mcap", "trial-0002.mcap"]


def test_open_session_fails_clearly_on_a_folder_that_is_not_a_session(tmp_path):
    with pytest.raises(ConfigError, match=r"is not a session folder \(no session.json\)") as caught:
        open_session(tmp_path)
    assert str(tmp_path) in str(caught.value)


def test_open_session_fails_clearly_on_a_missing_folder(tmp_path):
    with pytest.raises(ConfigError, match="is not a session folder"):
        open_session(tmp_path / "nowhere")


def test_a_folder_holding_sessions_is_refused_with_the_sessions_inside_it_named(tmp_path):
    # `rig run --out DIR` records into a new folder inside DIR: DIR itself is easy to pass
    first = create_session(tmp_path, _record("slip", seed=1, n=2))
    second = create_session(tmp_path, _record("pick", seed=2, n=2))
    with pytest.raises(ConfigError) as caught:
        open_session(tmp_path)
    message = str(caught.value)
    assert "is not a session folder" in message
    assert str(first.path) in message and str(second.path) in message
