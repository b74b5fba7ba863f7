"""Label sidecars: `labels/trial-NNNN.json`, one per trial, versioned.

A label file holds event times on the session clock (integer ns) — slip intervals,
separation, failure — the outcome they imply, who made them (`auto`, or a person's
name), when, and how. The class of every sample follows from the events by one rule
(`CLASS_RULE`, applied by `TrialLabels.classes`):

1. at or after `failure_ns`: `failed_grasp`;
2. at or after `separation_ns`: `successful_pick`;
3. inside a slip interval `[start_ns, end_ns)`: `slip`;
4. otherwise: `no_slip`.

A trial ends in at most one way, so a label has a failure or a separation, never both,
and slip intervals end by then. Each write bumps `revision` and keeps a line of history;
labels a person reviewed are never overwritten by automatic ones.
"""

import hashlib
import json
import os
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from datasets.errors import LabelError
from rig.samples import GRASP_STATES

SCHEMA = "rig-labels/1"
LABELS_DIR = "labels"
AUTO = "auto"
REVIEWED = "reviewed"
CLASS_RULE = (
    "failed_grasp at or after failure_ns; else successful_pick at or after separation_ns; "
    "else slip inside any [start_ns, end_ns); else no_slip"
)
CLASS_CODES = {name: i for i, name in enumerate(GRASP_STATES)}
# one colour per class in every plot: the label plots here and the analysis figures
CLASS_COLOURS = {
    "no_slip": "#9e9e9e",
    "slip": "#ff9f1c",
    "failed_grasp": "#e63946",
    "successful_pick": "#2a9d3f",
}
_NO_SLIP, _SLIP, _FAILED, _PICKED = (CLASS_CODES[s] for s in GRASP_STATES)


@dataclass
class TrialLabels:
    """The labelled events of one trial and where they came from."""

    trial: int
    file: str
    file_sha256: str
    slips: list[tuple[int, int]] = field(default_factory=list)
    separation_ns: int | None = None
    failure_ns: int | None = None
    source: str = AUTO  # auto | reviewed
    labeller: str = AUTO  # "auto", or the reviewer's name
    created: str = ""
    method: dict = field(default_factory=dict)
    trial_start_ns: int = 0
    qa: str = "pass"  # pass | fail (a reviewer rejected the trial)
    note: str = ""
    revision: int = 0
    history: list[dict] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.slips = sorted((int(a), int(b)) for a, b in self.slips)
        problems = self.problems()
        if problems:
            raise LabelError(
                f"labels of trial {self.trial} are inconsistent: {'; '.join(problems)}"
            )

    def problems(self) -> list[str]:
        out = []
        if self.failure_ns is not None and self.separation_ns is not None:
            out.append("a trial ends in a failure or a separation, not both")
        if self.source not in (AUTO, REVIEWED):
            out.append(f"source must be {AUTO!r} or {REVIEWED!r}, not {self.source!r}")
        if self.qa not in ("pass", "fail"):
            out.append(f"qa must be 'pass' or 'fail', not {self.qa!r}")
        end = self.end_ns
        previous = None
        for a, b in self.slips:
            if b <= a:
                out.append(f"slip [{a}, {b}) is empty or reversed")
            if previous is not None and a < previous:
                out.append(f"slip starting at {a} overlaps the one before")
            if end is not None and b > end:
                out.append(f"slip [{a}, {b}) runs past the end of the grasp at {end}")
            previous = b
        return out

    @property
    def end_ns(self) -> int | None:
        """When the grasp ended (failure or separation), if it did."""
        return self.failure_ns if self.failure_ns is not None else self.separation_ns

    @property
    def outcome(self) -> str:
        if self.failure_ns is not None:
            return "failed_grasp"
        if self.separation_ns is not None:
            return "successful_pick"
        return "no_slip"

    @property
    def slipped(self) -> bool:
        return bool(self.slips)

    def classes(self, t_ns: np.ndarray) -> np.ndarray:
        """Class code (index into `GRASP_STATES`) of each time, by `CLASS_RULE`."""
        t = np.asarray(t_ns, dtype=np.int64)
        out = np.full(t.shape, _NO_SLIP, dtype=np.int8)
        for a, b in self.slips:
            out[(t >= a) & (t < b)] = _SLIP
        if self.separation_ns is not None:
            out[t >= self.separation_ns] = _PICKED
        if self.failure_ns is not None:
            out[t >= self.failure_ns] = _FAILED
        return out

    def same_events(self, other: "TrialLabels") -> bool:
        return (
            self.slips == other.slips
            and self.separation_ns == other.separation_ns
            and self.failure_ns == other.failure_ns
            and self.qa == other.qa
        )

    def to_json(self) -> dict:
        return {
            "schema": SCHEMA,
            "trial": self.trial,
            "file": self.file,
            "file_sha256": self.file_sha256,
            "revision": self.revision,
            "source": self.source,
            "labeller": self.labeller,
            "created": self.created,
            "method": self.method,
            "trial_start_ns": self.trial_start_ns,
            "events": {
                "slips": [{"start_ns": a, "end_ns": b} for a, b in self.slips],
                "separation_ns": self.separation_ns,
                "failure_ns": self.failure_ns,
            },
            "outcome": self.outcome,
            "slipped": self.slipped,
            "qa": {"status": self.qa, "note": self.note},
            "class_rule": CLASS_RULE,
            "history": self.history,
        }

    @classmethod
    def from_json(cls, d: dict) -> "TrialLabels":
        if d.get("schema") != SCHEMA:
            raise LabelError(f"label schema {d.get('schema')!r} is not {SCHEMA!r}")
        ev = d["events"]
        labels = cls(
            trial=int(d["trial"]),
            file=d["file"],
            file_sha256=d["file_sha256"],
            slips=[(s["start_ns"], s["end_ns"]) for s in ev.get("slips", [])],
            separation_ns=ev.get("separation_ns"),
            failure_ns=ev.get("failure_ns"),
            source=d["source"],
            labeller=d["labeller"],
            created=d.get("created", ""),
            method=d.get("method", {}),
            trial_start_ns=int(d.get("trial_start_ns", 0)),
            qa=d.get("qa", {}).get("status", "pass"),
            note=d.get("qa", {}).get("note", ""),
            revision=int(d.get("revision", 0)),
            history=list(d.get("history", [])),
        )
        if d.get("outcome", labels.outcome) != labels.outcome:
            raise LabelError(
                f"labels of trial {labels.trial} say outcome {d['outcome']!r} but their events "
                f"imply {labels.outcome!r}"
            )
        return labels


def label_path(session_dir: Path, trial: int) -> Path:
    return Path(session_dir) / LABELS_DIR / f"trial-{trial:04d}.json"


def read_labels(session_dir: Path, trial: int) -> TrialLabels | None:
    """The labels of one trial, or None where there are none yet."""
    path = label_path(session_dir, trial)
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
        if not isinstance(data, dict):
            raise LabelError("it holds no JSON object")
        labels = TrialLabels.from_json(data)
    except OSError as e:
        raise LabelError(f"{path} cannot be read ({e.strerror or e})") from e
    except (LabelError, KeyError, TypeError, ValueError, AttributeError) as e:
        detail = str(e) if isinstance(e, LabelError | ValueError) else f"{type(e).__name__}: {e}"
        raise LabelError(
            f"{path} is not a label file this suite reads ({detail}); fix it, or move it "
            "away and label the trial again"
        ) from None
    if labels.trial != trial:
        raise LabelError(
            f"{path} holds the labels of trial {labels.trial}, not {trial}; move it to "
            f"{label_path(session_dir, labels.trial).name} or label the trial again"
        )
    return labels


def write_labels(session_dir: Path, labels: TrialLabels) -> tuple[str, TrialLabels]:
    """Write `labels` as the next revision; returns (what happened, the labels on disk).

    What happened is `written`, `unchanged` (automatic labels equal to those on file) or
    `kept-reviewed` (automatic labels never replace a person's).
    """
    path = label_path(session_dir, labels.trial)
    old = read_labels(session_dir, labels.trial)
    if old is not None:
        if labels.source == AUTO and old.source == REVIEWED:
            return "kept-reviewed", old
        if (
            labels.source == old.source == AUTO
            and labels.same_events(old)
            and labels.method == old.method
            and labels.file == old.file
            and labels.file_sha256 == old.file_sha256
        ):
            return "unchanged", old
        labels.revision = old.revision + 1
        labels.history = [
            *old.history,
            {
                "revision": old.revision,
                "source": old.source,
                "labeller": old.labeller,
                "created": old.created,
                "outcome": old.outcome,
            },
        ]
    else:
        labels.revision = 1
    labels.created = labels.created or now_iso()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(labels.to_json(), indent=2) + "\n")
    os.replace(tmp, path)
    return "written", labels


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def now_iso() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")
