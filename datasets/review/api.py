"""What the review page asks for and sends, as plain functions over a session folder.

`ReviewApp` answers the page's JSON API without any HTTP: the session's trials with
their label status, one trial's traces, events and per-sample classes, one camera
frame's own JPEG bytes, and a person's review of a trial. A review goes through
`datasets.labelling.review_trial`, the path `rig label review` takes, so the page and
the command line write the same sidecar revision under the same rules. Trial files are
only ever read.

Times go to the page as integer nanoseconds since the trial's start (`trial_start_ns`
of its labels), so a handle dropped on a sample lands on that sample exactly; the page
sends times back in seconds since the start, as `rig label review` takes them.
"""

import json
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from acquisition.session import open_session
from datasets.errors import DatasetError, LabelError
from datasets.labelling import review_trial, trial_files
from datasets.labels import CLASS_RULE, REVIEWED, TrialLabels, read_labels
from datasets.plots import COLOURS, IMU_NAMES, bulk_limits, gyro_z_lines
from datasets.trialdata import TrialData, read_trial
from rig.samples import GRASP_STATES

MAX_BODY_BYTES = 64 * 1024
MARKED_EVENTS = ("pull_started", "release_fired", "pull_finished", "gripper_opened")
_CACHED_TRIALS = 4


class NotFoundError(DatasetError):
    """The page asked for a trial or a frame the session does not have."""


class ConflictError(LabelError):
    """The labels on file changed after the page loaded them."""


class ReviewRequest(BaseModel):
    """A person's review of one trial, as the page sends it."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

    reviewer: str = Field(max_length=100)
    based_on_revision: int = Field(ge=0)
    slips: list[tuple[float, float]] = Field(max_length=200)
    ending: Literal["held", "separation", "failure"]
    ending_s: float | None = None
    verdict: Literal["accept", "reject"]
    reason: str = Field(default="", max_length=500)
    note: str = Field(default="", max_length=500)


class ReviewApp:
    """The review page's answers for one session folder."""

    def __init__(self, session_dir: Path, reviewer: str = "") -> None:
        self.session_dir = open_session(session_dir).path
        self.reviewer = reviewer
        self._trials: OrderedDict[Path, TrialData] = OrderedDict()
        self._read_lock = threading.Lock()
        self._write_lock = threading.Lock()

    def session(self) -> dict:
        """The session's finished trials and their labels' status, with the class colours."""
        return {
            "session": self.session_dir.name,
            "reviewer": self.reviewer,
            "classes": list(GRASP_STATES),
            "colours": COLOURS,
            "class_rule": CLASS_RULE,
            "trials": [
                _summary(n, path, read_labels(self.session_dir, n))
                for n, path in trial_files(self.session_dir)
            ],
        }

    def trial(self, n: int) -> dict:
        """One trial: its traces on one time axis, events, labels and per-sample classes."""
        path = self._path(n)
        data = self._read(path)
        labels = read_labels(self.session_dir, n)
        t0 = labels.trial_start_ns if labels is not None else data.start_ns
        board_t = data.board_t - t0
        # (title, unit, lines, the limits its axis stays within or None)
        series: list[tuple[str, str, list, tuple[float, float] | None]] = [
            ("load cell", "N", [("force", "loadcell", data.force_n)], None)
        ]
        for name, title in (("tension", "tension"), ("ir", "IR"), ("tactile", "tactile")):
            if name in data.board:
                series.append((title, "counts", [(name, "board", data.board[name])], None))
        accel = data.board.get("accel")
        if accel is not None and accel.ndim == 3:
            mags = np.linalg.norm(accel, axis=2)
            lines = [(IMU_NAMES[i], "board", mags[:, i]) for i in range(mags.shape[1])]
            series.append(("|accel|", "m/s²", lines, None))
        # the fingers' z rate is how fast they bend under the pull (a few °/s against
        # offsets of tens, and shocks of hundreds): less its median, on the bulk's axis
        rates = [(v, name) for v, name in gyro_z_lines(data) if v is not None]
        if rates:
            lines = [(name, "board", v) for v, name in rates]
            series.append(("gyro z − median", "°/s", lines, bulk_limits([v for v, _ in rates])))
        return {
            "trial": n,
            "file": path.name,
            "summary": _summary(n, path, labels),
            "timelines": {"board": board_t.tolist(), "loadcell": (data.loadcell_t - t0).tolist()},
            "span_ns": [int(board_t[0]), int(board_t[-1])] if len(board_t) else [0, 0],
            "panels": [
                {
                    "title": title,
                    "unit": unit,
                    "lines": [_line(*line) for line in lines],
                    # the axis never reaches past these, however far a shock does
                    "clip": clip,
                }
                for title, unit, lines, clip in series
            ],
            "markers": [
                {"kind": e.kind, "t_ns": e.t_ns - t0}
                for e in data.events
                if e.kind in MARKED_EVENTS
            ],
            "camera_ns": (data.camera_t - t0).tolist(),
            "labels": None if labels is None else _events(labels, t0),
            "classes": None if labels is None else labels.classes(data.board_t).tolist(),
        }

    def frame(self, n: int, k: int) -> bytes:
        """The camera's own JPEG bytes of frame `k` of trial `n`."""
        data = self._read(self._path(n))
        if not 0 <= k < len(data.jpegs):
            raise NotFoundError(f"trial {n} has {len(data.jpegs)} camera frames, not a frame {k}")
        return data.jpegs[k]

    def review(self, n: int, body: bytes) -> dict:
        """Write the review in `body` (a JSON `ReviewRequest`) as the next label revision."""
        request = parse_review(body)
        path = self._path(n)
        span = self._span_s(n, path)
        times = [t for slip in request.slips for t in slip]
        if request.ending != "held":
            if request.ending_s is None:
                raise LabelError(f"a {request.ending} needs its time (ending_s)")
            times.append(request.ending_s)
        elif request.ending_s is not None:
            raise LabelError("a trial that was held has no ending time")
        outside = [t for t in times if not span[0] <= t <= span[1]]
        if outside:
            raise LabelError(
                f"{outside[0]:.3f} s is outside trial {n} ({span[0]:.3f}–{span[1]:.3f} s)"
            )
        if request.verdict == "reject" and not request.reason.strip():
            raise LabelError("a rejected trial needs the reason")
        with self._write_lock:
            on_file = read_labels(self.session_dir, n)
            if on_file is not None and on_file.revision != request.based_on_revision:
                raise ConflictError(
                    f"the labels of trial {n} are at revision {on_file.revision} now, not "
                    f"{request.based_on_revision} as loaded ({on_file.labeller}): reload the trial"
                )
            labels = review_trial(
                self.session_dir,
                n,
                request.reviewer,
                slips=[(a, b) for a, b in request.slips],
                separation_s=request.ending_s if request.ending == "separation" else None,
                failure_s=request.ending_s if request.ending == "failure" else None,
                ends=request.ending == "held",
                reject=request.reason.strip() if request.verdict == "reject" else None,
                note=request.note,
            )
        return {
            "summary": _summary(n, path, labels),
            "labels": _events(labels, labels.trial_start_ns),
        }

    def _path(self, n: int) -> Path:
        for number, path in trial_files(self.session_dir):
            if number == n:
                return path
        raise NotFoundError(f"{self.session_dir.name} has no finished trial {n}")

    def _read(self, path: Path) -> TrialData:
        with self._read_lock:
            if path in self._trials:
                self._trials.move_to_end(path)
                return self._trials[path]
        data = read_trial(path)
        with self._read_lock:
            self._trials[path] = data
            while len(self._trials) > _CACHED_TRIALS:
                self._trials.popitem(last=False)
        return data

    def _span_s(self, n: int, path: Path) -> tuple[float, float]:
        data = self._read(path)
        if not len(data.board_t):
            raise LabelError(f"trial {n} has no /board samples to label")
        labels = read_labels(self.session_dir, n)
        t0 = labels.trial_start_ns if labels is not None else data.start_ns
        return (data.board_t[0] - t0) / 1e9, (data.board_t[-1] - t0) / 1e9


def parse_review(body: bytes) -> ReviewRequest:
    """The review in a request body, or a `LabelError` that says what is wrong with it."""
    if len(body) > MAX_BODY_BYTES:
        raise LabelError(f"a review is at most {MAX_BODY_BYTES} bytes, not {len(body)}")
    try:
        return ReviewRequest.model_validate_json(body)
    except ValidationError as e:
        first = e.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "the body"
        raise LabelError(f"review not understood: {where}: {first['msg']}") from None


def _line(name: str, timeline: str, values: np.ndarray) -> dict:
    finite = np.where(np.isfinite(values), values, np.nan)
    # four significant digits are more than a trace on screen shows, and a third the JSON
    rounded = [None if np.isnan(v) else float(f"{v:.4g}") for v in finite.tolist()]
    return {"name": name, "timeline": timeline, "values": rounded}


def _events(labels: TrialLabels, t0: int) -> dict:
    return {
        "slips_ns": [[a - t0, b - t0] for a, b in labels.slips],
        "separation_ns": None if labels.separation_ns is None else labels.separation_ns - t0,
        "failure_ns": None if labels.failure_ns is None else labels.failure_ns - t0,
        "trial_start_ns": labels.trial_start_ns,
    }


def _summary(n: int, path: Path, labels: TrialLabels | None) -> dict:
    if labels is None:
        return {"trial": n, "file": path.name, "labelled": False}
    return {
        "trial": n,
        "file": path.name,
        "labelled": True,
        "outcome": labels.outcome,
        "slips": len(labels.slips),
        "reviewed": labels.source == REVIEWED,
        "labeller": labels.labeller,
        "revision": labels.revision,
        "created": labels.created,
        "qa": labels.qa,
        "note": labels.note,
    }


def dumps(payload: dict) -> bytes:
    """The page's JSON: compact, UTF-8."""
    return json.dumps(payload, separators=(",", ":"), ensure_ascii=False).encode()
