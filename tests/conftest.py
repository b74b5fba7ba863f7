"""Shared fixtures: simulated sessions recorded once per test session, in a temp folder."""

from pathlib import Path

import pytest

from rig.commands.run import prepare_run
from rig.config import load_rig


def record_session(out: Path, protocol: str, n: int, seed: int):
    """Run `n` trials of `protocol` on the built-in simulated rig; return the prepared run."""
    config, source = load_rig(None)
    prepared = prepare_run(config, source, "", protocol, n, seed, out)
    prepared.rig.connect()
    try:
        prepared.runner.run()
    finally:
        prepared.rig.close()
    return prepared


@pytest.fixture(scope="session")
def slip_session(tmp_path_factory):
    return record_session(tmp_path_factory.mktemp("slip"), "slip", 5, 7)


@pytest.fixture(scope="session")
def pick_session(tmp_path_factory):
    return record_session(tmp_path_factory.mktemp("pick"), "pick", 5, 7)


@pytest.fixture(autouse=True)
def wide_terminal(monkeypatch):
    """rich wraps at the terminal width; tests read whole lines."""
    monkeypatch.setenv("COLUMNS", "200")
