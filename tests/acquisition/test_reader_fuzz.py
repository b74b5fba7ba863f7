"""The trial reader and the integrity check on damaged files (hypothesis).

A file damaged anywhere — bytes overwritten, lost or cut off — is never passed as
intact by `check_file`, from MCAP's CRCs alone; the reader and the check raise nothing
but `RecordingError` (the check raises nothing at all). `bench/fuzz_parsers.py` runs
the same over 10^4 files.
"""

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from acquisition import TrialRecorder, events_channel
from acquisition.channels import ChannelSpec
from acquisition.integrity import check_file
from acquisition.reader import TrialFile
from rig.errors import RecordingError
from rig.samples import Sample


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    """A small trial file by the suite's own recorder: 300 messages in small chunks."""
    path = tmp_path_factory.mktemp("fuzz") / "trial-0001.mcap"
    board = ChannelSpec("/board", "rig.Test", "jsonschema", b"{}", "json", lambda p, t: p)
    with TrialRecorder(path, [board, events_channel()], {"trial": "1"}, chunk_size=2048) as rec:
        for i in range(300):
            rec.put(Sample("/board", i * 6_666_667, i * 6_666_667, b'{"seq": %d}' % i))
        rec.finish({"status": "complete"})
    return path.read_bytes()


def test_the_undamaged_file_is_intact(original, tmp_path):
    path = tmp_path / "trial.mcap"
    path.write_bytes(original)
    check = check_file(path)
    assert check.intact and check.outcome["status"] == "complete"
    assert sum(1 for _ in TrialFile(path).messages()) == 300


damage = st.one_of(
    st.tuples(st.just("overwrite"), st.integers(0, 10**6), st.binary(min_size=1, max_size=8)),
    st.tuples(st.just("drop"), st.integers(0, 10**6), st.integers(1, 64)),
    st.tuples(st.just("cut"), st.integers(0, 10**6), st.just(0)),
)


@given(damage)
@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
def test_a_damaged_file_is_never_intact_and_never_crashes_the_reader(original, tmp_path, change):
    how, at, what = change
    data = bytearray(original)
    i = at % len(data)
    if how == "overwrite":
        data[i : i + len(what)] = what
        del data[len(original) :]
    elif how == "drop":
        del data[i : i + what]
    else:
        del data[i:]
    if bytes(data) == original:
        return
    path = tmp_path / "damaged.mcap"
    path.write_bytes(bytes(data))
    check = check_file(path)
    assert not check.intact, f"{how} at {i} passed"
    try:
        for _ in TrialFile(path).messages():
            pass
    except RecordingError as e:
        assert "damaged.mcap" in str(e)
