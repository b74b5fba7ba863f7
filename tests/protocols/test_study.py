"""Simulated studies: sessions as tasks, each from its own recorded seed, locally or on a
Dask cluster (a LocalCluster in this process), with the same outcomes either way."""

import json

from distributed import LocalCluster

from acquisition import open_session
from protocols.study import run_study, session_seeds
from rig_suite.cli import main


def _outcomes(study) -> list[tuple[int, dict]]:
    return [(s.seed, s.results) for s in study.sessions]


def test_a_study_records_each_session_from_its_own_seed(tmp_path):
    study = run_study("slip", 2, 1, seed=3, out=tmp_path, jobs=1)
    assert study.seeds == session_seeds(3, 2) and len(set(study.seeds)) == 2
    record = json.loads((study.path / "study.json").read_text())
    assert record["session_seeds"] == study.seeds and record["n"] == 1
    for summary, seed in zip(study.sessions, study.seeds, strict=True):
        session = open_session(summary.path)
        assert session.record.seed == seed and session.record.protocol == "slip"
        assert session.path.parent == study.path / "sessions"
        assert summary.trials == 1 and not summary.error
        assert list(session.path.glob("trial-0001*.mcap"))
    assert record["totals"] == study.totals() and sum(study.totals().values()) == 2
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        address = cluster.scheduler_address
        remote = run_study("slip", 2, 1, seed=3, out=tmp_path, scheduler=address)
    assert remote.path != study.path
    assert _outcomes(remote) == _outcomes(study)
    assert json.loads((remote.path / "study.json").read_text())["where"] == address


def test_the_study_command_prints_every_session(tmp_path, capsys):
    args = ["study", "--protocol", "pick", "--sessions", "2", "--n", "1", "--seed", "5"]
    assert main([*args, "--jobs", "1", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for seed in session_seeds(5, 2):
        assert str(seed) in out
    assert "pick: 2 sessions × 1 trials" in out and "study: " in out
    assert main(["study", "--protocol", "nope", "--sessions", "1", "--n", "1"]) == 2
