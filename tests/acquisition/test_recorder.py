"""The trial recorder: one MCAP file per trial, written by one thread, crash-safe at flush()."""

import dataclasses
import hashlib
import json
import os
import shutil
import threading
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory

from acquisition import RecorderStats, TrialRecorder, open_trial, recover_partial
from acquisition.channels import IMAGE_SCHEMA, json_channel
from acquisition.channels import image_channel as make_image_channel
from rig.errors import RecordingError
from rig.features import Feature
from rig.samples import CameraFrame, Event, ForceReading, Sample

JPEG = b"\xff\xd8\xff\xe0 a tiny jpeg \xff\xd9"
FORCE = json_channel("/force", ForceReading, (Feature("force_n", "float64", (), "N"),), 150)
EVENTS = json_channel("/events", Event)
CAMERA = make_image_channel("/camera", (Feature("jpeg", "bytes"),), 30)
# The wait for the writer thread to put a flush on disk: bounded, never part of a result.
DISK_DEADLINE_S = 10.0


def force(i: int) -> Sample:
    t = 1_000_000_000 + i * 6_666_667
    return Sample("/force", t, t + 500, ForceReading(force_n=0.25 * i))


def event(i: int, kind: str = "phase") -> Sample:
    t = 1_000_000_000 + i * 100_000_000
    return Sample("/events", t, t, Event(kind=kind, detail={"i": i}))


def frame(i: int) -> Sample:
    t = 1_000_000_000 + i * 33_333_333
    return Sample("/camera", t, t + 1000, CameraFrame(JPEG + bytes([i]), 1280, 720))


def recorder(folder: Path, channels, **kwargs) -> TrialRecorder:
    kwargs.setdefault("fsync_interval_s", 3600.0)  # only flush() and finish() sync in tests
    return TrialRecorder(
        folder / "trial-0001.mcap", channels, {"trial": "1", "seed": "7"}, **kwargs
    )


def read(path: Path):
    """Summary, metadata and decoded messages of a finished file, with the plain reader."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        messages = []
        for schema, channel, message in reader.iter_messages():
            if schema.name == IMAGE_SCHEMA:
                data = DecoderFactory().decoder_for("protobuf", schema)(message.data)
            else:
                data = json.loads(message.data)
            messages.append((channel.topic, message.log_time, message.publish_time, data))
    return summary, metadata, messages


def scanned_messages(path: Path) -> int:
    """How many messages a linear scan finds in a (possibly unfinished) file."""
    count = 0
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                count += type(record).__name__ == "Message"
        except Exception:  # the open end of a file that is still being written
            pass
    return count


def wait_until_on_disk(path: Path, n_messages: int) -> None:
    deadline = time.monotonic() + DISK_DEADLINE_S
    while scanned_messages(path) < n_messages:
        if time.monotonic() > deadline:
            raise AssertionError(f"{n_messages} messages never reached {path.name}")
        time.sleep(0.005)


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# --- files ---------------------------------------------------------------------------


def test_writes_a_partial_while_open_and_renames_it_on_finish(tmp_path):
    rec = recorder(tmp_path, [FORCE]).start()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trial-0001.mcap.partial"]

    rec.put(force(0))
    stats = rec.finish({"status": "ok"})

    assert sorted(p.name for p in tmp_path.iterdir()) == ["trial-0001.mcap"]
    assert stats.path == tmp_path / "trial-0001.mcap"
    assert stats.bytes == stats.path.stat().st_size
    assert stats.sha256 == sha256(stats.path)


def test_the_file_holds_every_message_with_schemas_and_metadata(tmp_path):
    rec = recorder(tmp_path, [FORCE, EVENTS, CAMERA]).start()
    samples = [force(i) for i in range(20)] + [event(i) for i in range(3)]
    samples += [frame(i) for i in range(4)]
    for s in samples:
        rec.put(s)
    stats = rec.finish({"status": "ok", "label": "slip"})

    summary, metadata, messages = read(stats.path)

    channels = {c.topic: c for c in summary.channels.values()}
    assert set(channels) == {"/force", "/events", "/camera"}
    schema = {t: summary.schemas[c.schema_id] for t, c in channels.items()}
    assert (schema["/force"].name, schema["/force"].encoding) == ("rig.ForceReading", "jsonschema")
    assert json.loads(schema["/force"].data)["properties"]["force_n"]["type"] == "number"
    assert (schema["/events"].name, schema["/events"].encoding) == ("rig.Event", "jsonschema")
    assert (schema["/camera"].name, schema["/camera"].encoding) == (IMAGE_SCHEMA, "protobuf")
    assert channels["/force"].message_encoding == "json"
    assert channels["/camera"].message_encoding == "protobuf"
    assert channels["/force"].metadata["rate_hz"] == "150"
    assert json.loads(channels["/force"].metadata["features"])[0]["unit"] == "N"

    by_topic = {t: [m for m in messages if m[0] == t] for t in channels}
    assert [m[3] for m in by_topic["/force"]] == [{"force_n": 0.25 * i} for i in range(20)]
    assert [(m[1], m[2]) for m in by_topic["/force"]] == [
        (s.log_time_ns, s.publish_time_ns) for s in samples[:20]
    ]
    assert [m[3]["detail"] for m in by_topic["/events"]] == [{"i": i} for i in range(3)]
    images = [m[3] for m in by_topic["/camera"]]
    assert [bytes(img.data) for img in images] == [JPEG + bytes([i]) for i in range(4)]
    assert {img.format for img in images} == {"jpeg"}
    assert {img.frame_id for img in images} == {"gripper_camera"}
    first = images[0].timestamp
    assert first.seconds * 1_000_000_000 + first.nanos == samples[23].log_time_ns

    assert metadata["trial"] == {"trial": "1", "seed": "7"}
    outcome = metadata["outcome"]
    assert (outcome["status"], outcome["label"]) == ("ok", "slip")
    assert outcome["messages/force"] == "20"
    assert outcome["messages/events"] == "3"
    assert outcome["messages/camera"] == "4"
    assert outcome["dropped/force"] == "0"

    assert stats.messages == {"/force": 20, "/events": 3, "/camera": 4}
    assert stats.dropped == {"/force": 0, "/events": 0, "/camera": 0}
    assert stats.first_ns["/force"] == samples[0].log_time_ns
    assert stats.last_ns["/force"] == samples[19].log_time_ns
    counts = summary.statistics.channel_message_counts
    assert {c.topic: counts[cid] for cid, c in summary.channels.items()} == stats.messages


def test_sequence_numbers_count_up_per_topic(tmp_path):
    rec = recorder(tmp_path, [FORCE, EVENTS]).start()
    for i in range(5):
        rec.put(force(i))
        rec.put(event(i))
    stats = rec.finish({"status": "ok"})
    with open(stats.path, "rb") as f:
        sequences: dict[str, list[int]] = {}
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            sequences.setdefault(channel.topic, []).append(message.sequence)
    assert sequences == {"/force": list(range(5)), "/events": list(range(5))}


def test_attachments_are_stored(tmp_path):
    rig_toml = b'name = "sim"\n'
    rec = TrialRecorder(
        tmp_path / "trial-0001.mcap", [FORCE], {"trial": "1"}, {"rig.toml": rig_toml}
    ).start()
    stats = rec.finish({"status": "ok"})
    with open(stats.path, "rb") as f:
        attachments = {a.name: a.data for a in make_reader(f).iter_attachments()}
    assert attachments == {"rig.toml": rig_toml}


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_every_compression_reads_back(tmp_path, compression):
    rec = recorder(tmp_path, [FORCE], compression=compression, chunk_size=1024).start()
    for i in range(300):
        rec.put(force(i))
    stats = rec.finish({"status": "ok"})
    _, _, messages = read(stats.path)
    assert [m[3]["force_n"] for m in messages] == [0.25 * i for i in range(300)]


@pytest.mark.parametrize("existing", ["trial-0001.mcap", "trial-0001.mcap.partial"])
def test_refuses_to_overwrite_an_existing_recording_and_leaves_it_untouched(tmp_path, existing):
    old = tmp_path / existing
    old.write_bytes(b"an earlier trial")

    with pytest.raises(RecordingError, match="never overwritten"):
        recorder(tmp_path, [FORCE])

    assert old.read_bytes() == b"an earlier trial"
    assert sorted(p.name for p in tmp_path.iterdir()) == [existing]


def test_a_trial_file_must_end_in_mcap(tmp_path):
    with pytest.raises(RecordingError, match=r"end in \.mcap"):
        TrialRecorder(tmp_path / "trial-0001.bag", [FORCE], {})
    assert list(tmp_path.iterdir()) == []


def test_a_sample_on_an_unregistered_topic_is_refused(tmp_path):
    rec = recorder(tmp_path, [FORCE]).start()
    with pytest.raises(RecordingError, match="no channel registered for /events"):
        rec.put(event(0))
    stats = rec.finish({"status": "ok"})
    assert stats.messages == {"/force": 0}


# --- full queues ---------------------------------------------------------------------


def test_a_full_queue_drops_and_counts_for_its_topic(tmp_path):
    tiny = dataclasses.replace(FORCE, queue_capacity=2)
    rec = recorder(tmp_path, [tiny, EVENTS], block_when_full=False).start()

    # holding the recorder's lock keeps the writer from draining: the queue stays full
    with rec._cond:
        for i in range(10):
            rec.put(force(i))
        rec.put(event(0))
        assert rec.dropped == {"/force": 8, "/events": 0}
    stats = rec.finish({"status": "ok"})

    assert stats.dropped == {"/force": 8, "/events": 0}
    assert stats.messages == {"/force": 2, "/events": 1}
    _, metadata, messages = read(stats.path)
    assert metadata["outcome"]["dropped/force"] == "8"
    assert metadata["outcome"]["messages/force"] == "2"
    assert metadata["outcome"]["dropped/events"] == "0"
    # the two that fitted are the first two put; the rest never reached the file
    assert [m[3]["force_n"] for m in messages if m[0] == "/force"] == [0.0, 0.25]


def test_blocking_when_full_drops_nothing(tmp_path):
    tiny_force = dataclasses.replace(FORCE, queue_capacity=2)
    tiny_events = dataclasses.replace(EVENTS, queue_capacity=2)
    rec = recorder(tmp_path, [tiny_force, tiny_events], block_when_full=True).start()

    producers = [
        threading.Thread(target=lambda: [rec.put(force(i)) for i in range(500)]),
        threading.Thread(target=lambda: [rec.put(event(i)) for i in range(200)]),
    ]
    for p in producers:
        p.start()
    for p in producers:
        p.join()
    stats = rec.finish({"status": "ok"})

    assert stats.dropped == {"/force": 0, "/events": 0}
    assert stats.messages == {"/force": 500, "/events": 200}
    _, metadata, messages = read(stats.path)
    assert [m[3]["force_n"] for m in messages if m[0] == "/force"] == [0.25 * i for i in range(500)]
    assert metadata["outcome"]["dropped/force"] == "0"


# --- errors in the writer thread -----------------------------------------------------


def test_a_payload_that_fails_to_encode_surfaces_on_finish(tmp_path):
    def broken(payload, log_time_ns):
        raise ValueError("payload is not JSON-serialisable")

    bad = dataclasses.replace(EVENTS, encode=broken)
    rec = recorder(tmp_path, [FORCE, bad]).start()
    rec.put(force(0))
    rec.put(event(0))

    with pytest.raises(RecordingError, match="payload is not JSON-serialisable") as caught:
        rec.finish({"status": "ok"})

    assert isinstance(caught.value.__cause__, ValueError)
    assert "trial-0001.mcap.partial" in str(caught.value)
    assert not (tmp_path / "trial-0001.mcap").exists()
    # and every later call keeps saying so instead of writing into a dead file
    with pytest.raises(RecordingError, match="payload is not JSON-serialisable"):
        rec.put(force(1))


def test_a_payload_of_the_wrong_type_surfaces_on_finish(tmp_path):
    rec = recorder(tmp_path, [CAMERA]).start()
    rec.put(Sample("/camera", 1, 1, ForceReading(force_n=1.0)))  # not a CameraFrame
    with pytest.raises(RecordingError, match="failed"):
        rec.finish({"status": "ok"})
    assert not (tmp_path / "trial-0001.mcap").exists()


# --- flush and crash recovery --------------------------------------------------------


def test_data_flushed_before_a_crash_is_recovered(tmp_path):
    live, crashed = tmp_path / "live", tmp_path / "crashed"
    live.mkdir()
    crashed.mkdir()
    rec = recorder(live, [FORCE, EVENTS]).start()
    for i in range(50):
        rec.put(force(i))
    rec.put(event(0, "pull_started"))
    rec.flush()
    wait_until_on_disk(rec.partial_path, 51)
    # a kill -9 now leaves the .partial as it is on disk
    partial = crashed / "trial-0001.mcap.partial"
    shutil.copyfile(rec.partial_path, partial)
    rec.finish({"status": "ok"})  # the live recorder goes on and finishes normally

    # unfinished: no summary, no footer, and the reader says what to do
    with pytest.raises(RecordingError, match="run `rig recover`"):
        open_trial(partial)

    before = sha256(partial)
    out, count = recover_partial(partial)

    assert out == crashed / "trial-0001.recovered.mcap"
    assert count == 51
    assert sha256(partial) == before
    summary, metadata, messages = read(out)
    assert open_trial(out).topics == {"/force": 50, "/events": 1}
    assert {c.topic for c in summary.channels.values()} == {"/force", "/events"}
    assert {s.name for s in summary.schemas.values()} == {"rig.ForceReading", "rig.Event"}
    assert [m[3]["force_n"] for m in messages if m[0] == "/force"] == [0.25 * i for i in range(50)]
    assert [m[3]["kind"] for m in messages if m[0] == "/events"] == ["pull_started"]
    assert metadata["trial"] == {"trial": "1", "seed": "7"}
    assert metadata["outcome"]["status"] == "crashed"
    assert metadata["outcome"]["recovered_messages"] == "51"


def test_a_flush_returns_once_the_os_has_the_data_and_the_fsync_follows(tmp_path, monkeypatch):
    rec = recorder(tmp_path, [FORCE, EVENTS])
    fsyncs_entered: list[int] = []
    fsyncs_finished: list[int] = []
    disk_may_finish = threading.Event()
    real_fsync = os.fsync

    def slow_disk(fd: int) -> None:
        # only the fsync of the flush below is slow: it is the first with all 51 in the file
        # (finish() fsyncs the folder after the rename, when there is no .partial)
        slow = rec.partial_path.exists() and scanned_messages(rec.partial_path) >= 51
        if slow:
            fsyncs_entered.append(fd)
            disk_may_finish.wait(DISK_DEADLINE_S)  # bounded: a flush that waits here fails
        real_fsync(fd)
        if slow:
            fsyncs_finished.append(fd)

    monkeypatch.setattr(os, "fsync", slow_disk)
    rec.start()
    for i in range(50):
        rec.put(force(i))
    rec.put(event(0, "pull_started"))
    rec.flush()

    # the runner goes on while the disk is still busy, and a kill -9 now keeps all 51
    assert fsyncs_finished == []
    assert scanned_messages(rec.partial_path) == 51
    deadline = time.monotonic() + DISK_DEADLINE_S
    while not fsyncs_entered and time.monotonic() < deadline:
        time.sleep(0.005)
    assert fsyncs_entered, "the writer never fsynced the flushed data"
    disk_may_finish.set()
    assert rec.finish({"status": "ok"}).messages == {"/force": 50, "/events": 1}


def test_recovery_never_overwrites_a_recovered_file(tmp_path):
    rec = recorder(tmp_path, [FORCE]).start()
    for i in range(5):
        rec.put(force(i))
    rec.flush()
    wait_until_on_disk(rec.partial_path, 5)
    partial = tmp_path / "crash" / "trial-0001.mcap.partial"
    partial.parent.mkdir()
    shutil.copyfile(rec.partial_path, partial)
    rec.finish({"status": "ok"})

    out, _ = recover_partial(partial)
    recovered = sha256(out)
    with pytest.raises(RecordingError, match="never overwritten"):
        recover_partial(partial)
    assert sha256(out) == recovered
    assert sorted(p.name for p in partial.parent.iterdir()) == [
        "trial-0001.mcap.partial",
        "trial-0001.recovered.mcap",
    ]


def test_recovery_keeps_every_complete_chunk_before_a_torn_tail(tmp_path):
    rec = recorder(tmp_path, [FORCE]).start()
    for i in range(10):
        rec.put(force(i))
    rec.flush()
    wait_until_on_disk(rec.partial_path, 10)
    first_flush = rec.partial_path.stat().st_size
    for i in range(10, 30):
        rec.put(force(i))
    rec.flush()
    wait_until_on_disk(rec.partial_path, 30)
    second_flush = rec.partial_path.stat().st_size
    data = rec.partial_path.read_bytes()
    rec.finish({"status": "ok"})
    # the crash came halfway through writing the second chunk
    partial = tmp_path / "crash" / "trial-0001.mcap.partial"
    partial.parent.mkdir()
    partial.write_bytes(data[: (first_flush + second_flush) // 2])

    out, count = recover_partial(partial)

    _, metadata, messages = read(out)
    assert count == 10
    assert [m[3]["force_n"] for m in messages] == [0.25 * i for i in range(10)]
    assert metadata["outcome"]["status"] == "crashed"
    assert metadata["outcome"]["torn_tail"] != "none"


def test_recovery_refuses_a_file_that_is_not_a_partial(tmp_path):
    finished = tmp_path / "trial-0001.mcap"
    finished.write_bytes(b"")
    with pytest.raises(RecordingError, match="not a .mcap.partial"):
        recover_partial(finished)


def test_messages_after_the_last_flush_are_not_claimed(tmp_path):
    rec = recorder(tmp_path, [FORCE]).start()
    for i in range(10):
        rec.put(force(i))
    rec.flush()
    wait_until_on_disk(rec.partial_path, 10)
    for i in range(10, 20):  # still in the writer's open chunk when the copy is taken
        rec.put(force(i))
    partial = tmp_path / "crash" / "trial-0001.mcap.partial"
    partial.parent.mkdir()
    shutil.copyfile(rec.partial_path, partial)
    rec.finish({"status": "ok"})

    out, count = recover_partial(partial)
    _, metadata, messages = read(out)
    assert count == 10
    assert [m[3]["force_n"] for m in messages] == [0.25 * i for i in range(10)]
    assert metadata["outcome"]["recovered_messages"] == "10"


def test_recorder_stats_is_what_finish_returns(tmp_path):
    rec = recorder(tmp_path, [FORCE]).start()
    stats = rec.finish({"status": "ok"})
    assert isinstance(stats, RecorderStats)
    assert stats.messages == {"/force": 0}
    assert stats.first_ns == {}


def test_a_flush_of_a_recorder_that_never_started_fails_instead_of_waiting_forever(tmp_path):
    rec = recorder(tmp_path, [FORCE])
    with pytest.raises(RecordingError, match="needs a started recorder"):
        rec.flush()
