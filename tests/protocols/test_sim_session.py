"""The simulated rig end to end, checked the way the issue's reviewer checks a session."""

import json
from collections import Counter

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader

from acquisition import open_trial

TOPICS = {"/board", "/camera/image", "/loadcell", "/arm/state", "/events", "/sim/truth"}


def _rate(times_ns) -> float:
    return (len(times_ns) - 1) / ((times_ns[-1] - times_ns[0]) / 1e9)


@pytest.fixture(scope="module", params=["slip", "pick"])
def session(request, slip_session, pick_session):
    return slip_session if request.param == "slip" else pick_session


def test_one_finished_mcap_per_trial_with_every_topic(session):
    files = session.session.trial_files()
    assert [f.name for f in files] == [f"trial-{i:04d}.mcap" for i in range(1, 6)]
    assert not list(session.session.path.glob("*.partial"))
    for f in files:
        with open(f, "rb") as stream:
            summary = make_reader(stream).get_summary()  # the plain mcap reader
        topics = {c.topic for c in summary.channels.values()}
        assert topics == TOPICS
        counts = summary.statistics.channel_message_counts
        assert all(counts[cid] > 0 for cid in summary.channels)


def test_board_at_150_hz_and_camera_at_30_fps(session):
    for f in session.session.trial_files():
        trial = open_trial(f)
        board = [m.log_time_ns for m in trial.messages("/board")]
        assert _rate(board) == pytest.approx(150, rel=0.01)
        frames = list(trial.messages("/camera/image"))
        assert _rate([m.log_time_ns for m in frames]) == pytest.approx(30, rel=0.01)
        assert trial.schemas["/camera/image"] == "foxglove.CompressedImage"
        for m in frames[:: max(1, len(frames) // 4)]:
            image = cv2.imdecode(np.frombuffer(m.data, np.uint8), cv2.IMREAD_COLOR)
            assert image.shape == (720, 1280, 3)
        arm = [m.log_time_ns for m in trial.messages("/arm/state")]
        assert _rate(arm) >= 100 * 0.99


def test_board_samples_are_in_device_units_and_ranges(slip_session):
    trial = open_trial(slip_session.session.trial_files()[0])
    board = [m.data for m in trial.messages("/board")]
    accel = np.array([b["accel"] for b in board])
    gyro = np.array([b["gyro"] for b in board])
    assert np.abs(accel).max() <= 32768 / 8192 * 9.80665 + 1e-4  # ±4 g full scale
    assert np.abs(gyro).max() <= np.radians(32768 / 65.5) + 1e-5  # ±500 °/s full scale
    assert np.abs(gyro).max() < np.radians(480)  # and the fingers never saturate the gyro
    assert np.median(accel[:, 2, 2]) == pytest.approx(9.81, abs=0.5)  # body IMU feels gravity
    for key in ("ir", "tension", "tactile"):
        values = np.array([b[key] for b in board])
        assert values.min() >= 0 and values.max() <= 1023
    seqs = np.array([b["seq"] for b in board])
    assert np.all(np.diff(seqs) % 65536 == 1)


def test_the_pull_moves_180_mm_in_minus_x_to_the_drawn_y_z_at_the_drawn_speed(session):
    for f in session.session.trial_files():
        trial = open_trial(f)
        meta = trial.metadata["trial"]
        events = {m.data["kind"]: m.log_time_ns for m in trial.messages("/events")}
        states = [(m.log_time_ns, m.data["pose"]) for m in trial.messages("/arm/state")]
        t = np.array([s[0] for s in states]) / 1e9
        xyz = np.array([s[1][:3] for s in states])
        start = xyz[t <= events["pull_started"] / 1e9][-1]
        end = xyz[-1]
        assert end[0] - start[0] == pytest.approx(-180, abs=1)
        assert end[1] - start[1] == pytest.approx(float(meta["dy_mm"]), abs=1)
        assert end[2] - start[2] == pytest.approx(float(meta["dz_mm"]), abs=1)
        speed = float(meta["speed_mm_s"])
        ramp = speed / float(meta["acceleration_mm_s2"])
        cruise = (t > events["pull_started"] / 1e9 + ramp + 0.05) & (
            t < events["pull_finished"] / 1e9 - ramp - 0.05
        )
        v = np.linalg.norm(np.diff(xyz[cruise], axis=0), axis=1) / np.diff(t[cruise])
        assert np.median(v) == pytest.approx(speed, rel=0.02)
        assert v.max() <= speed * 1.02


def _final_states(prepared):
    out = Counter()
    for f in prepared.session.trial_files():
        truth = list(open_trial(f).messages("/sim/truth"))
        out[truth[-1].data["state"]] += 1
    return out


def test_slip_sessions_end_mostly_in_failed_grasps(slip_session):
    states = _final_states(slip_session)
    assert states["failed_grasp"] > sum(states.values()) / 2


def test_pick_sessions_end_mostly_in_successful_picks(pick_session):
    states = _final_states(pick_session)
    assert states["successful_pick"] > sum(states.values()) / 2
    events = [
        m.data
        for f in pick_session.session.trial_files()
        for m in open_trial(f).messages("/events")
    ]
    fired = [e for e in events if e["kind"] == "release_fired"]
    assert fired and all(e["source"] == "sim-operator" for e in fired)


def test_slip_precedes_failure_and_arises_when_tension_exceeds_capacity(slip_session):
    """Failure is physics: the fruit slid first, and tension reached the grip's capacity.

    The realistic grip's static limit varies along the finger (patchy friction), grows
    towards the tips (the converging fingers) and with the session's supply pressure, so
    the capacity is a band around 2·μs·grip."""
    supply = slip_session.rig.config.sim.grasp.supply_variation
    files, checked = slip_session.session.trial_files(), 0
    for f in files:
        trial = open_trial(f)
        meta = trial.metadata["trial"]
        capacity = (
            2 * float(meta["specimen.static_friction"]) * float(meta["specimen.grip_force_n"])
        )
        patchy = float(meta["specimen.friction_patchiness"])
        wedge = float(meta["specimen.wedge_gain"])
        low = 0.85 * capacity * (1 - patchy) * (1 - supply)
        high = 1.05 * capacity * (1 + patchy) * (1 + wedge) * (1 + supply)
        truth = [m.data for m in trial.messages("/sim/truth")]
        states = [t["state"] for t in truth]
        if "failed_grasp" not in states:
            continue
        first_slip = states.index("slip")
        assert first_slip < states.index("failed_grasp")
        assert truth[first_slip]["tension_n"] >= low
        assert max(t["tension_n"] for t in truth[:first_slip]) <= high
        checked += 1
    assert checked > len(files) / 2  # most slip trials fail: most were checked


def test_failure_empties_the_sensors_and_the_camera(slip_session):
    """After a failure IR, tactile and the camera's red pixels fall far below their seated
    levels (not to zero: ambient IR, and red-brown clutter in the lab behind)."""
    for f in slip_session.session.trial_files():
        trial = open_trial(f)
        truth = [(m.log_time_ns, m.data["state"]) for m in trial.messages("/sim/truth")]
        failed_at = next((t for t, s in truth if s == "failed_grasp"), None)
        if failed_at is None:
            continue
        events = {m.data["kind"]: m.log_time_ns for m in trial.messages("/events")}
        board = [(m.log_time_ns, m.data) for m in trial.messages("/board")]
        pull = events["pull_started"]
        seated = [b for t, b in board if pull - 0.2e9 < t < pull]
        after = [b for t, b in board if t > failed_at + 0.3e9]
        for key in ("ir", "tactile"):
            assert np.mean([b[key] for b in after]) < 0.3 * np.mean([b[key] for b in seated])
        frames = [(m.log_time_ns, m.data) for m in trial.messages("/camera/image")]
        late = next(d for t, d in frames if t > failed_at + 0.2e9)
        held = next(d for t, d in frames if t > pull - 0.1e9)
        assert _red_pixels(late) < 0.2 * _red_pixels(held)
        return
    pytest.fail("no trial failed")


def _red_pixels(jpeg: bytes) -> int:
    hsv = cv2.cvtColor(
        cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2HSV
    )
    low = cv2.inRange(hsv, (0, 120, 60), (10, 255, 255))
    high = cv2.inRange(hsv, (170, 120, 60), (180, 255, 255))
    return int(np.count_nonzero(low | high))


def test_journal_records_every_trial_with_the_file_hash(session):
    import hashlib

    entries = session.session.journal.entries()
    finished = [e for e in entries if e["kind"] == "trial_finished"]
    assert [e["trial"] for e in finished] == [1, 2, 3, 4, 5]
    for e in finished:
        data = (session.session.path / e["file"]).read_bytes()
        assert hashlib.sha256(data).hexdigest() == e["sha256"]
    assert entries[-1]["kind"] == "session_finished"


def test_session_json_holds_the_whole_schedule(session):
    record = json.loads((session.session.path / "session.json").read_text())
    assert record["seed"] == 7 and len(record["schedule"]) == 5
    for trial in record["schedule"]:
        assert 15 <= trial["pull"]["speed_mm_s"] <= 25
        assert -40 <= trial["pull"]["dy_mm"] <= 40 and -15 <= trial["pull"]["dz_mm"] <= 15
        assert trial["peak_speed_mm_s"] <= trial["pull"]["speed_mm_s"] * 1.001
        assert set(trial["specimen"]) >= {"diameter_mm", "mass_g", "grip_force_n"}
    assert record["versions"]["mcap"] and record["schema_version"] == 1
    assert record["protocol_origin"]["distribution"] == "rig-suite"
