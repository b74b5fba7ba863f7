"""Small simulated sessions for the label and dataset tests, recorded once per test run.

They run the ideal simulated world: these tests check the labeller's and the dataset
builder's exact figures (events to the sample, a pixel count that falls to zero); the
realistic world's are in tests/rig/test_realistic_world.py and docs/simulation.md.

The originals stay untouched (labelled automatically once); a test that changes files
works on a copy from `copy_session`.
"""

import shutil
from pathlib import Path

from datasets.labelling import label_session
from tests.conftest import record_session

N_TRIALS = 4
SEED = 11
_recorded: dict[tuple[str, str], Path] = {}


def session(base: Path, protocol: str) -> Path:
    """A labelled session of `protocol` (N_TRIALS trials, SEED), recorded once under base."""
    key = (str(base), protocol)
    if key not in _recorded:
        out = Path(base) / f"datasets-{protocol}"
        prepared = record_session(out, protocol, N_TRIALS, SEED, profile="ideal")
        path = Path(prepared.session.path)
        label_session(path)
        _recorded[key] = path
    return _recorded[key]


def copy_session(src: Path, dest_parent: Path) -> Path:
    dest = Path(dest_parent) / src.name
    shutil.copytree(src, dest)
    return dest
