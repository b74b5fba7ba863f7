"""`rig label serve` without a browser: the JSON API, the token, static files, bodies."""

import hashlib
import http.client
import json
import re
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import datasets.review
from datasets.build import BuildConfig, build_dataset
from datasets.errors import LabelError
from datasets.labels import read_labels
from datasets.plots import COLOURS
from datasets.review.api import ConflictError, NotFoundError, ReviewApp
from datasets.review.server import STATIC, ReviewServer, static_files
from datasets.trialdata import read_trial
from rig_suite.cli import main
from tests.datasets_sessions import N_TRIALS, copy_session, session


@pytest.fixture(scope="module")
def slip(tmp_path_factory):
    return session(tmp_path_factory.getbasetemp(), "slip")


@pytest.fixture
def work(tmp_path, slip):
    return copy_session(slip, tmp_path)


@pytest.fixture
def served(work):
    server = ReviewServer(ReviewApp(work, reviewer="Ada"))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server
    server.shutdown()
    thread.join(timeout=5)
    server.close()


def _review(labels, **changes) -> bytes:
    body = {
        "reviewer": "Ada",
        "based_on_revision": labels.revision,
        "slips": [
            [(a - labels.trial_start_ns) / 1e9, (b - labels.trial_start_ns) / 1e9]
            for a, b in labels.slips
        ],  # fmt: skip
        "ending": "failure" if labels.failure_ns is not None else "separation",
        "ending_s": ((labels.end_ns or 0) - labels.trial_start_ns) / 1e9,
        "verdict": "accept",
    }
    body.update(changes)
    return json.dumps(body).encode()


def _trial_files(session: Path) -> dict[str, str]:
    return {
        str(p.relative_to(session)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(session.rglob("*"))
        if p.is_file() and "labels" not in p.parts
    }


def test_the_session_lists_every_trial_with_its_labels_and_the_plot_colours(slip):
    answer = ReviewApp(slip).session()
    assert [t["trial"] for t in answer["trials"]] == list(range(1, N_TRIALS + 1))
    first = answer["trials"][0]
    labels = read_labels(slip, 1)
    assert first["labelled"] and not first["reviewed"]
    assert (first["outcome"], first["revision"], first["labeller"]) == (
        labels.outcome,
        1,
        "auto",
    )
    assert answer["colours"] == COLOURS
    assert answer["classes"] == ["no_slip", "slip", "failed_grasp", "successful_pick"]


def test_a_trial_has_every_trace_on_one_time_axis_with_its_events_and_classes(slip):
    answer = ReviewApp(slip).trial(1)
    data = read_trial(slip / "trial-0001.mcap")
    labels = read_labels(slip, 1)
    t0 = labels.trial_start_ns
    assert answer["timelines"]["board"] == (data.board_t - t0).tolist()
    assert answer["timelines"]["loadcell"] == (data.loadcell_t - t0).tolist()
    titles = [p["title"] for p in answer["panels"]]
    assert titles == ["load cell", "tension", "IR", "tactile", "|accel|", "gyro z − median"]
    force = answer["panels"][0]["lines"][0]["values"]
    np.testing.assert_allclose(force, data.force_n, rtol=1e-3, atol=1e-3)
    tension = answer["panels"][1]["lines"][0]["values"]
    assert tension == data.board["tension"].tolist()
    imus = ["IMU 0, left finger", "IMU 1, right finger", "IMU 2, body"]
    assert [line["name"] for line in answer["panels"][4]["lines"]] == imus
    # the gyros: each IMU's z rate in °/s less its median, to the four digits sent
    gyro = answer["panels"][5]
    assert (gyro["unit"], [line["name"] for line in gyro["lines"]]) == ("°/s", imus)
    rates = np.degrees(data.board["gyro"][:, :, 2])
    for i, line in enumerate(gyro["lines"]):
        expected = rates[:, i] - np.median(rates[:, i])
        np.testing.assert_allclose(line["values"], expected, rtol=1e-3, atol=1e-6)
    # its axis shows the bulk of the samples, not the valve's and the release's shocks
    sent = np.array([line["values"] for line in gyro["lines"]], dtype=float)
    low, high = gyro["clip"]
    bulk_low, bulk_high = np.percentile(sent, [2, 98])
    assert low < bulk_low and bulk_high < high
    assert high - low < (bulk_high - bulk_low) * 2.0 + 1.0
    assert np.abs(sent).max() > max(-low, high)
    assert [p["clip"] for p in answer["panels"][:5]] == [None] * 5
    # the per-sample classes are exactly the class rule's over the board samples
    assert answer["classes"] == labels.classes(data.board_t).tolist()
    assert answer["labels"]["failure_ns"] == labels.failure_ns - t0
    assert answer["labels"]["slips_ns"] == [[a - t0, b - t0] for a, b in labels.slips]
    assert answer["camera_ns"] == (data.camera_t - t0).tolist()
    assert {m["kind"] for m in answer["markers"]} >= {"pull_started", "pull_finished"}


def test_a_camera_frame_is_the_trials_own_jpeg(slip):
    app = ReviewApp(slip)
    data = read_trial(slip / "trial-0002.mcap")
    assert app.frame(2, 17) == data.jpegs[17]
    assert app.frame(2, 17)[:2] == b"\xff\xd8"
    with pytest.raises(NotFoundError, match=f"has {len(data.jpegs)} camera frames"):
        app.frame(2, len(data.jpegs))
    with pytest.raises(NotFoundError, match="no finished trial 99"):
        app.trial(99)


def test_a_review_writes_the_next_revision_and_a_dataset_build_takes_it(tmp_path, work):
    before = _trial_files(work)
    auto = read_labels(work, 1)
    data = read_trial(work / "trial-0001.mcap")
    moved = int(data.board_t[np.searchsorted(data.board_t, auto.failure_ns) + 40])
    t0 = auto.trial_start_ns
    answer = ReviewApp(work).review(1, _review(auto, ending_s=(moved - t0) / 1e9, note="late"))
    labels = read_labels(work, 1)
    assert (labels.revision, labels.source, labels.labeller) == (2, "reviewed", "Ada")
    assert labels.failure_ns == moved  # on the board sample it was dropped on
    assert labels.slips == auto.slips and labels.note == "late"
    assert labels.history == [
        {
            "revision": 1,
            "source": "auto",
            "labeller": "auto",
            "created": auto.created,
            "outcome": auto.outcome,
        }
    ]
    assert answer["summary"]["revision"] == 2 and answer["summary"]["reviewed"]
    assert answer["labels"]["failure_ns"] == moved - t0
    # a second review builds on the first, and history keeps both
    ReviewApp(work).review(2, _review(read_labels(work, 2), verdict="reject", reason="bruised"))
    assert read_labels(work, 2).qa == "fail" and read_labels(work, 2).note == "bruised"
    assert _trial_files(work) == before  # trial files, session.json, journal: untouched
    assert sorted(p.name for p in (work / "labels").iterdir()) == [
        f"trial-{n:04d}.json" for n in range(1, N_TRIALS + 1)
    ]
    manifest = build_dataset(
        tmp_path / "ds", [work], config=BuildConfig(seed=0, workers=1), skip_bad=True
    )
    entries = {s["trial"]: s for s in manifest["sources"]}
    assert entries[1]["labels"]["revision"] == 2 and entries[1]["labels"]["labeller"] == "Ada"
    assert [e["trial"] for e in manifest["excluded"]] == [2]
    assert "rejected by Ada in review" in manifest["excluded"][0]["reason"]


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"ending_s": 1e6}, "outside trial 1"),
        ({"slips": [[-1.0, 0.5]]}, "outside trial 1"),
        ({"slips": [[2.0, 1.0]]}, "empty or reversed"),
        ({"slips": [[1.0, 2.0], [1.5, 2.5]]}, "overlap"),
        ({"ending": "held", "ending_s": 1.0}, "held has no ending time"),
        ({"ending": "separation", "ending_s": None}, "needs its time"),
        ({"verdict": "reject", "reason": "  "}, "needs the reason"),
        ({"reviewer": " "}, "reviewer's name"),
        ({"surprise": 1}, "surprise: Extra inputs are not permitted"),
        ({"ending_s": "3.2"}, "ending_s: Input should be a valid number"),
        ({"ending": "both"}, "ending: Input should be 'held', 'separation' or 'failure'"),
        ({"based_on_revision": -1}, "based_on_revision"),
        ({"slips": [[1.0, 2.0, 3.0]]}, "slips.0"),
    ],
)
def test_a_review_the_labels_cannot_hold_is_refused_and_nothing_is_written(work, changes, message):
    on_disk = (work / "labels" / "trial-0001.json").read_bytes()
    with pytest.raises(LabelError, match=re.escape(message)):
        ReviewApp(work).review(1, _review(read_labels(work, 1), **changes))
    assert (work / "labels" / "trial-0001.json").read_bytes() == on_disk


def test_a_review_of_labels_that_changed_since_they_were_loaded_is_refused(work):
    auto = read_labels(work, 1)
    ReviewApp(work).review(1, _review(auto))
    with pytest.raises(ConflictError, match="at revision 2 now, not 1"):
        ReviewApp(work).review(1, _review(auto))
    assert read_labels(work, 1).revision == 2


def test_not_json_or_too_large_a_body_is_refused(work):
    app = ReviewApp(work)
    with pytest.raises(LabelError, match="review not understood"):
        app.review(1, b"reviewer=Ada")
    with pytest.raises(LabelError, match="review not understood"):
        app.review(1, b'{"reviewer": "Ada", "ending_s": NaN}')
    with pytest.raises(LabelError, match="at most 65536 bytes"):
        app.review(1, b" " * 70_000)


def _get(server, path, token=True, host=None, headers=None):
    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
    sep = "&" if "?" in path else "?"
    url = f"{path}{sep}token={server.token}" if token else path
    conn.putrequest("GET", url, skip_host=True)
    conn.putheader("Host", host or f"127.0.0.1:{server.port}")
    for k, v in (headers or {}).items():
        conn.putheader(k, v)
    conn.endheaders()
    response = conn.getresponse()
    body = response.read()
    conn.close()
    return response, body


def _post(server, path, body, headers):
    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
    conn.request("POST", f"{path}?token={server.token}", body=body, headers=headers)
    response = conn.getresponse()
    data = response.read()
    conn.close()
    return response.status, data


ROUTES = ["/", "/static/app.js", "/api/session", "/api/trials/1", "/api/trials/1/frames/0"]


@pytest.mark.parametrize("path", ROUTES)
def test_every_request_needs_the_token(served, path):
    response, _ = _get(served, path)
    assert response.status == 200
    response, body = _get(served, path, token=False)
    assert response.status == 403 and b"token" in body
    response, _ = _get(served, f"{path}?token=not-the-token", token=False)
    assert response.status == 403
    response, _ = _get(served, path, token=False, headers={"X-Rig-Token": served.token})
    assert response.status == 200


def test_a_post_without_the_token_writes_nothing(served, work):
    on_disk = (work / "labels" / "trial-0001.json").read_bytes()
    conn = http.client.HTTPConnection("127.0.0.1", served.port, timeout=10)
    body = _review(read_labels(work, 1))
    conn.request("POST", "/api/trials/1/review", body, {"Content-Type": "application/json"})
    assert conn.getresponse().status == 403
    conn.close()
    assert (work / "labels" / "trial-0001.json").read_bytes() == on_disk


def test_it_listens_on_127_0_0_1_only_and_answers_only_its_own_host_name(served):
    assert served._httpd.server_address[0] == "127.0.0.1"
    assert served.url == f"http://127.0.0.1:{served.port}/?token={served.token}"
    assert len(served.token) >= 32
    response, _ = _get(served, "/api/session", host=f"localhost:{served.port}")
    assert response.status == 200
    response, _ = _get(served, "/api/session", host=f"attacker.example:{served.port}")
    assert response.status == 403


@pytest.mark.parametrize(
    "path",
    [
        "/static/../api.py",
        "/static/%2e%2e/api.py",
        "/static/..%2fapi.py",
        "/static//etc/passwd",
        "/static/app.js/../../server.py",
        "/static/index.html",
        "/../../../../etc/passwd",
        "/api/trials/1/frames/-1",
        "/api/trials/%31",
        "/api/trials/1e3",
    ],
)
def test_nothing_outside_the_shipped_files_is_served(served, path):
    response, body = _get(served, path)
    assert response.status == 404
    assert b"import" not in body and b"root:" not in body


def test_a_number_in_other_digits_is_not_a_trial(served):
    with socket.create_connection(("127.0.0.1", served.port), timeout=10) as s:
        # the request line is read as Latin-1, where the byte B2 is "²", which isdigit()
        s.sendall(
            f"GET /api/trials/\u00b2?token={served.token} HTTP/1.1\r\n".encode("latin-1")
            + f"Host: 127.0.0.1:{served.port}\r\nConnection: close\r\n\r\n".encode()
        )
        answer = b"".join(iter(lambda: s.recv(65536), b""))
    assert answer.startswith(b"HTTP/1.0 404")


def test_the_page_carries_its_token_and_needs_no_network(served):
    response, page = _get(served, "/")
    assert response.getheader("Content-Type") == "text/html; charset=utf-8"
    assert f"static/app.js?token={served.token}".encode() in page
    assert "default-src 'none'" in response.getheader("Content-Security-Policy")
    assert response.getheader("Referrer-Policy") == "no-referrer"
    for name, content in static_files().items():
        text = content.decode()
        # no CDN, no web font, nothing fetched from anywhere but this server
        assert not re.search(r"(?<![\w.])(https?:)?//[\w-]+\.[\w.-]+/", text.replace(
            'xmlns="http://www.w3.org/2000/svg"', ""
        )), name  # fmt: skip
        assert "@import" not in text and "fonts.g" not in text, name


def test_every_file_the_page_loads_ships_in_the_package_and_is_served(served):
    shipped = {p.name for p in (Path(datasets.review.__file__).parent / "static").iterdir()}
    assert shipped == {"index.html", *STATIC}
    _, page = _get(served, "/")
    loaded = set(re.findall(rb'(?:src|href)="static/([\w.]+)\?token=', page))
    assert {name.decode() for name in loaded} == set(STATIC)
    for name, kind in STATIC.items():
        response, body = _get(served, f"/static/{name}")
        assert response.status == 200 and response.getheader("Content-Type") == kind
        assert body == static_files()[name]


def test_post_bodies_must_be_json_of_a_bounded_size(served, work):
    body = _review(read_labels(work, 1))
    status, data = _post(served, "/api/trials/1/review", body, {"Content-Type": "text/plain"})
    assert status == 415
    big = b"{" + b" " * 70_000 + b"}"
    status, data = _post(served, "/api/trials/1/review", big, {"Content-Type": "application/json"})
    assert status == 413
    status, data = _post(
        served, "/api/trials/1/review", b"{}", {"Content-Type": "application/json"}
    )
    assert status == 400 and b"review not understood" in data
    status, data = _post(served, "/api/trials/1/review", body, {"Content-Type": "application/json"})
    assert status == 200 and json.loads(data)["summary"]["revision"] == 2
    status, data = _post(served, "/api/trials/1/review", body, {"Content-Type": "application/json"})
    assert status == 409 and b"reload the trial" in data


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM])
def test_rig_label_serve_prints_its_address_and_stops_on_ctrl_c_or_sigterm(work, stop):
    command = [sys.executable, "-m", "rig_suite", "label", "serve", str(work), "--trial", "3"]
    proc = subprocess.Popen(
        [*command, "--reviewer", "Ada"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        lines = [proc.stdout.readline(), proc.stdout.readline()]
        match = re.search(r"http://127\.0\.0\.1:(\d+)/\?token=([\w-]+)&trial=3$", lines[1].strip())
        assert match, lines
        conn = http.client.HTTPConnection("127.0.0.1", int(match[1]), timeout=10)
        conn.request("GET", f"/api/session?token={match[2]}")
        response = conn.getresponse()
        assert response.status == 200 and json.loads(response.read())["reviewer"] == "Ada"
        conn.close()
    finally:
        proc.send_signal(stop)
        out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    assert "stopped" in out


def test_rig_label_serve_stops_on_ctrl_c_though_started_with_sigint_ignored(work):
    """A script's background job inherits SIGINT ignored; Ctrl-C must still stop it."""
    command = [sys.executable, "-m", "rig_suite", "label", "serve", str(work)]
    proc = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )
    try:
        lines = [proc.stdout.readline(), proc.stdout.readline()]
        assert re.search(r"http://127\.0\.0\.1:\d+/\?token=", lines[1]), lines
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            out, err = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
    assert proc.returncode == 0, err
    assert "stopped" in out


def test_rig_label_serve_stops_at_once_though_a_browser_holds_a_connection_open(work):
    """A browser opens connections ahead of need; one that never sends a request must not
    keep the command running after Ctrl-C for the handler's 30 s timeout."""
    command = [sys.executable, "-m", "rig_suite", "label", "serve", str(work)]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    idle = None
    try:
        lines = [proc.stdout.readline(), proc.stdout.readline()]
        match = re.search(r"http://127\.0\.0\.1:(\d+)/\?token=([\w-]+)$", lines[1].strip())
        assert match, lines
        idle = socket.create_connection(("127.0.0.1", int(match[1])), timeout=10)
        # a request on a second connection is answered only after the server has taken
        # the first one (one accept loop, in order): its handler is then waiting
        conn = http.client.HTTPConnection("127.0.0.1", int(match[1]), timeout=10)
        conn.request("GET", f"/api/session?token={match[2]}")
        assert conn.getresponse().status == 200
        conn.close()
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
        if idle is not None:
            idle.close()
    assert proc.returncode == 0, err
    assert "stopped" in out


def test_a_port_in_use_is_a_one_line_error(work, served, capsys):
    assert main(["label", "serve", str(work), "--port", str(served.port)]) == 2
    err = capsys.readouterr().out
    assert f"cannot listen on 127.0.0.1:{served.port}" in err and "another port" in err
