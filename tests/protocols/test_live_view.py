"""The live view: a Foxglove WebSocket client sees every recorded stream at its rate, with
the trial file's schemas; a viewer that falls behind costs the feeder nothing."""

import base64
import json
import threading
import time

import pytest
from mcap.reader import make_reader

from acquisition.channels import json_channel
from acquisition.live import LiveServer, LiveViewError
from protocols import start_session
from protocols.results import RunStopped
from rig.samples import ForceReading, Sample
from tests.foxglove_client import FoxgloveClient, rate_hz

SECONDS = 3.0  # of session time each stream is watched for
TOLERANCE = 0.15  # a halved (or doubled) rate fails by far


def _watched_enough(client: FoxgloveClient, topics: list[str]) -> bool:
    messages = client.received.messages
    events = [json.loads(p)["kind"] for _, _, p in messages.get("/events", [])]
    spans = [
        (m[-1][0] - m[0][0]) / 1e9 if len(m := messages.get(t, [])) > 1 else 0 for t in topics
    ]
    return "recording_started" in events and min(spans) >= SECONDS


def test_a_live_session_serves_every_recorded_stream_at_its_rate(tmp_path):
    run = start_session("slip", 1, seed=5, out=tmp_path, live=0)
    try:
        assert run.live.url.startswith("ws://127.0.0.1:")
        assert run.rig.clock.runs_by_itself  # a live view paces the simulated rig
        streams = [s.topic for s in run.rig.streams]
        client = FoxgloveClient(run.live.url).start()
        stopped: list[BaseException] = []

        def work() -> None:
            try:
                run.run()
            except RunStopped as e:
                stopped.append(e)

        worker = threading.Thread(target=work)
        worker.start()
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not _watched_enough(client, streams):
            time.sleep(0.05)
        received = client.stop()
        run.runner.request_stop("the test has seen enough")
        worker.join(30)
        assert stopped and not worker.is_alive()
        stats = run.live.stats()
    finally:
        run.close()
    assert set(received.channels) == {*streams, "/events"}
    assert {"/board", "/loadcell", "/camera/image", "/arm/state"} <= set(streams)
    for topic in streams:
        nominal = float(received.channels[topic]["metadata"]["rate_hz"])
        got = rate_hz(received.messages[topic])
        assert abs(got - nominal) <= TOLERANCE * nominal, (topic, got, nominal)
    assert sum(stats.dropped.values()) == 0
    board = json.loads(received.messages["/board"][-1][2])
    assert {"seq", "device_time_us", "accel", "gyro", "ir", "tension", "tactile"} <= set(board)
    assert b"\xff\xd8" in received.messages["/camera/image"][-1][2]  # the camera's JPEG
    # the schemas are the trial file's, byte for byte
    (result,) = run.runner.results
    with open(run.session.path / result.file, "rb") as f:
        summary = make_reader(f).get_summary()
    recorded = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
    assert set(recorded) == set(received.channels)
    for topic, schema in recorded.items():
        live = received.channels[topic]
        assert (live["schemaName"], live["schemaEncoding"]) == (schema.name, schema.encoding)
        text = live["schema"]
        data = text.encode() if schema.encoding == "jsonschema" else base64.b64decode(text)
        assert data == schema.data, topic


def _slow_channel(release: threading.Event, capacity: int):
    """A /loadcell channel whose encoder waits for `release`: a sender that falls behind."""
    spec = json_channel("/loadcell", ForceReading)
    encode = spec.encode

    def slow(payload, t):
        release.wait(10)
        return encode(payload, t)

    return type(spec)(**{**spec.__dict__, "encode": slow, "queue_capacity": capacity})


def test_a_viewer_that_falls_behind_loses_the_oldest_samples_and_never_blocks():
    release = threading.Event()
    with LiveServer([_slow_channel(release, capacity=4)], port=0) as server:
        unwatched = Sample("/loadcell", 1, 1, ForceReading(force_n=-1.0))
        server.put(unwatched)  # nobody subscribes yet: nothing is queued
        assert server.stats().dropped["/loadcell"] == 0
        client = FoxgloveClient(server.url).start()
        deadline = time.monotonic() + 10
        while "/loadcell" not in server._wanted and time.monotonic() < deadline:
            time.sleep(0.01)
        for i in range(11):  # the sender is stuck on the first; 4 fit behind it
            server.put(Sample("/loadcell", 1000 + i, 1000 + i, ForceReading(force_n=float(i))))
            if i == 0:
                while server._queues["/loadcell"]:  # the sender has taken sample 0
                    time.sleep(0.001)
        assert server.stats().dropped["/loadcell"] == 6  # every put returned at once
        release.set()
        while client.count("/loadcell") < 5 and time.monotonic() < deadline:
            time.sleep(0.01)
        received = client.stop()
    forces = [json.loads(p)["force_n"] for _, _, p in received.messages["/loadcell"]]
    assert forces == [0.0, 7.0, 8.0, 9.0, 10.0]  # the first, then the newest four
    assert server.stats().sent["/loadcell"] == 5


def test_a_port_in_use_is_named_and_leaves_no_session_behind(tmp_path):
    channels = [json_channel("/loadcell", ForceReading)]
    with LiveServer(channels, port=0) as first:
        second = LiveServer(channels, port=first.port)
        with pytest.raises(LiveViewError, match=f"cannot listen on 127.0.0.1:{first.port}"):
            second.start()
        with pytest.raises(LiveViewError):
            start_session("slip", 1, seed=1, out=tmp_path / "sessions", live=first.port)
    assert not (tmp_path / "sessions").exists()


def test_the_shipped_layout_is_current_and_reads_recorded_fields():
    from pathlib import Path

    from acquisition.live_layout import layout_json, message_paths
    from protocols.recording import recording_channels
    from rig.config import load_rig
    from rig.factory import build_rig

    shipped = Path(__file__).parents[2] / "docs" / "foxglove" / "rig-layout.json"
    assert shipped.read_text(encoding="utf-8") == layout_json()
    rig = build_rig(load_rig(None)[0], seed=1)
    schemas = {c.topic: c for c in recording_channels(rig)}
    for path in message_paths():
        topic, _, fields = path.partition(".")
        assert topic in schemas, path
        if not fields:
            continue
        node = json.loads(schemas[topic].schema_data)
        for name in fields.replace("]", "").replace("[", ".").split("."):
            # an array index reads the items' schema
            node = node["items"] if name.isdigit() else node["properties"][name]
        assert node.get("type") in ("number", "integer", "string", "array") or "enum" in node, path


def _payloads(path) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list[tuple[int, bytes]]] = {}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message.log_time, message.data))
    return out


def test_watching_a_simulated_session_changes_no_recorded_byte(tmp_path):
    files = {}
    for name, live in (("plain", None), ("watched", 0)):
        run = start_session("slip", 1, seed=9, out=tmp_path / name, realtime=False, live=live)
        client = FoxgloveClient(run.live.url).start() if live is not None else None
        (result,) = run.run()
        if client is not None:
            assert client.stop().messages["/board"]  # it did watch
        files[name] = _payloads(run.session.path / result.file)
    assert files["watched"] == files["plain"]
