"""One trial file read into arrays: the board timeline, the load cell, events, frames.

Everything the labeller, the plots and the dataset build need comes through here, so a
trial is decoded once. Board fields and their units come from the channel metadata
`features` that the device declared, never from a list kept here.
"""

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from acquisition.reader import open_trial
from datasets.errors import DatasetError

BOARD = "/board"
LOADCELL = "/loadcell"
CAMERA = "/camera/image"
EVENTS = "/events"
TRUTH = "/sim/truth"
DEFAULT_TOPICS = (BOARD, LOADCELL, CAMERA, EVENTS)


@dataclass(frozen=True)
class TrialEvent:
    """An entry of the `/events` channel."""

    t_ns: int
    kind: str
    source: str = "runner"
    detail: dict = field(default_factory=dict)


@dataclass
class TrialData:
    """A trial's messages as arrays on the session clock (integer ns)."""

    path: Path
    metadata: dict[str, dict[str, str]]
    topics: dict[str, int]
    board_t: np.ndarray
    board: dict[str, np.ndarray]  # declared field -> (n, *shape)
    board_features: list[dict]  # the channel's declared features, in order
    board_seq: np.ndarray
    loadcell_t: np.ndarray
    force_n: np.ndarray
    events: list[TrialEvent]
    camera_t: np.ndarray
    jpegs: list[bytes]
    truth_t: np.ndarray | None = None
    truth_state: np.ndarray | None = None  # str array
    truth_displacement_mm: np.ndarray | None = None
    channel_metadata: dict[str, dict[str, str]] = field(default_factory=dict)

    def truth_states(self) -> tuple[np.ndarray, np.ndarray]:
        """(times, grasp states) of the simulated truth; a DatasetError where there is none."""
        if self.truth_t is None or self.truth_state is None:
            raise DatasetError(f"{self.path} has no simulated truth (/sim/truth)")
        return self.truth_t, self.truth_state

    @property
    def trial_index(self) -> int:
        return int(self.metadata.get("trial", {}).get("trial", "0") or 0)

    @property
    def outcome(self) -> dict[str, str]:
        return self.metadata.get("outcome", {})

    @property
    def start_ns(self) -> int:
        """Trial time zero: `recording_started`, else the first board sample."""
        for e in self.events:
            if e.kind == "recording_started":
                return e.t_ns
        return int(self.board_t[0]) if len(self.board_t) else 0

    def event_times(self, kind: str) -> list[int]:
        return [e.t_ns for e in self.events if e.kind == kind]


def read_trial(path: Path, topics=DEFAULT_TOPICS, truth: bool = False) -> TrialData:
    """Decode the topics of one trial file; `truth` adds `/sim/truth` where present."""
    trial = open_trial(path)
    wanted = list(topics) + ([TRUTH] if truth and TRUTH in trial.topics else [])
    board_msgs: list[tuple[int, dict]] = []
    lc: list[tuple[int, float]] = []
    events: list[TrialEvent] = []
    cam_t: list[int] = []
    jpegs: list[bytes] = []
    truth_rows: list[tuple[int, str, float]] = []
    for m in trial.messages(*wanted):
        topic, d = m.topic, m.data
        if topic == CAMERA and isinstance(d, bytes):
            cam_t.append(m.log_time_ns)
            jpegs.append(d)
            continue
        if not isinstance(d, dict):  # the reader decodes JSON topics to dicts, frames to bytes
            raise DatasetError(f"{path}: a {topic} message is not what the topic carries")
        if topic == BOARD:
            board_msgs.append((m.log_time_ns, d))
        elif topic == LOADCELL:
            lc.append((m.log_time_ns, d["force_n"]))
        elif topic == EVENTS:
            events.append(
                TrialEvent(m.log_time_ns, d["kind"], d.get("source", ""), d.get("detail", {}))
            )
        elif topic == TRUTH:
            truth_rows.append((m.log_time_ns, d["state"], d["displacement_mm"]))
    features = _declared(trial.channel_metadata(BOARD))
    board_t = np.array([t for t, _ in board_msgs], dtype=np.int64)
    board = {}
    for f in features:
        name = f["name"]
        values = [d.get(name) for _, d in board_msgs]
        if board_msgs and all(v is None for v in values):
            continue  # declared but not sent (an optional field such as the bridge ADC's)
        shape = tuple(f.get("shape", ()))
        try:
            nan = np.full(shape, np.nan).tolist() if shape else np.nan
            board[name] = np.array(
                [nan if v is None else v for v in values], dtype=np.float64
            ).reshape((len(board_msgs), *shape))
        except ValueError as e:
            raise DatasetError(
                f"{path}: /board field {name!r} does not match its declaration"
            ) from e
    seq = np.array([d.get("seq", 0) for _, d in board_msgs], dtype=np.int64)
    lc_arr = np.array(lc, dtype=np.float64).reshape(-1, 2)
    data = TrialData(
        path=Path(path),
        metadata=trial.metadata,
        topics=trial.topics,
        board_t=board_t,
        board=board,
        board_features=features,
        board_seq=seq,
        loadcell_t=lc_arr[:, 0].astype(np.int64),
        force_n=lc_arr[:, 1],
        events=events,
        camera_t=np.array(cam_t, dtype=np.int64),
        jpegs=jpegs,
        channel_metadata={t: trial.channel_metadata(t) for t in trial.topics},
    )
    if truth_rows:
        data.truth_t = np.array([r[0] for r in truth_rows], dtype=np.int64)
        data.truth_state = np.array([r[1] for r in truth_rows])
        data.truth_displacement_mm = np.array([r[2] for r in truth_rows], dtype=np.float64)
    return data


def _declared(channel_metadata: dict[str, str]) -> list[dict]:
    try:
        return json.loads(channel_metadata.get("features", "[]"))
    except json.JSONDecodeError:
        return []
