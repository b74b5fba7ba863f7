"""Which trials of a session can go into a dataset, and why the others cannot.

Cheap checks run on the folder, the journal and the label files before anything is
decoded: a crashed trial (only a `.partial`, or a `.recovered` copy), an aborted one, no
labels, labels a reviewer rejected, labels made for another version of the file.
`qa_problems` checks a decoded trial: required topics, dropped messages, sequence gaps,
the board's rate; a file that cannot be read is named by the build itself.
"""

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from acquisition.integrity import check_file
from acquisition.session import open_session
from datasets.errors import DatasetError, LabelError
from datasets.labels import TrialLabels, label_path, read_labels
from datasets.trialdata import BOARD, CAMERA, EVENTS, LOADCELL, TrialData

# trial-0003.mcap, trial-0003.r2.mcap (a re-run), trial-0003.r2.mcap.partial (crashed),
# trial-0003.recovered.mcap (rebuilt from a crash)
_TRIAL = re.compile(r"trial-(\d{4})(?:\.r(\d+))?\.(mcap|mcap\.partial|recovered\.mcap)")


@dataclass(frozen=True)
class QAConfig:
    """What a recorded trial must satisfy to go into a dataset."""

    required_topics: tuple[str, ...] = (BOARD, LOADCELL, CAMERA, EVENTS)
    max_dropped: int = 0
    max_sequence_gaps: int = 0
    rate_tolerance: float = 0.05  # the board's measured rate within ±5 % of its declared one

    def as_dict(self) -> dict:
        return {
            "required_topics": list(self.required_topics),
            "max_dropped": self.max_dropped,
            "max_sequence_gaps": self.max_sequence_gaps,
            "rate_tolerance": self.rate_tolerance,
        }


@dataclass
class TrialSource:
    """One trial of one session, as found on disk."""

    session_dir: Path
    session_name: str
    session_uid: str
    trial: int
    path: Path | None
    labels: TrialLabels | None = None
    labels_path: Path | None = None
    journal_sha256: str | None = None
    problem: str | None = None
    superseded: list[str] = field(default_factory=list)  # older finished attempts

    @property
    def trial_id(self) -> str:
        return f"{self.session_uid[:8]}-{self.trial:04d}"

    @property
    def name(self) -> str:
        return f"{self.session_name}/trial-{self.trial:04d}"


def trial_files_by_kind(session_dir: Path) -> dict[int, dict[str, list[Path]]]:
    """Per trial number, its files by kind (`final`, `partial`, `recovered`), oldest first."""
    found: dict[int, dict[str, list[tuple[int, Path]]]] = {}
    for p in Path(session_dir).iterdir():
        m = _TRIAL.fullmatch(p.name)
        if m:
            kind = {"mcap": "final", "mcap.partial": "partial"}.get(m.group(3), "recovered")
            attempt = int(m.group(2) or 1)
            found.setdefault(int(m.group(1)), {}).setdefault(kind, []).append((attempt, p))
    return {
        n: {kind: [p for _, p in sorted(files)] for kind, files in kinds.items()}
        for n, kinds in found.items()
    }


def finished_trials(session_dir: Path) -> list[tuple[int, Path]]:
    """(number, file) of each trial's newest finished attempt, which supersedes the others."""
    return [
        (n, kinds["final"][-1])
        for n, kinds in sorted(trial_files_by_kind(session_dir).items())
        if kinds.get("final")
    ]


def discover(session_dir: Path) -> list[TrialSource]:
    """Every trial the session folder or its journal knows of, each checked cheaply."""
    session = open_session(session_dir)
    uid = session.record.uid
    by_file: dict[str, dict] = {}  # the journal's last word on each finished file
    started = set()
    for e in session.journal.entries():
        if e.get("kind") in ("trial_finished", "trial_aborted") and e.get("file"):
            by_file[e["file"]] = e
        elif e.get("kind") == "trial_started" and "trial" in e:
            started.add(int(e["trial"]))
    files = trial_files_by_kind(session.path)
    out = []
    for n in sorted(set(files) | started):
        found = files.get(n, {})
        final = found.get("final", [])
        src = TrialSource(session.path, session.path.name, uid, n, final[-1] if final else None)
        src.superseded = [p.name for p in final[:-1]]
        out.append(src)
        if src.path is None:
            if found.get("recovered"):
                src.problem = "crashed mid-trial (only a recovered copy); not used for datasets"
            elif found.get("partial"):
                src.problem = "crashed mid-trial (only a .partial); recover it with `rig recover`"
            else:
                src.problem = "started in the journal but its file is missing"
            continue
        entry = by_file.get(src.path.name, {})
        src.journal_sha256 = entry.get("sha256") or None
        if src.journal_sha256:  # cheap: one hash; a file without one is checked as it is read
            check = check_file(src.path, src.journal_sha256)
            if not check.intact:
                src.problem = f"{src.path.name} is corrupt: {check.problem}"
                continue
        if entry.get("kind") == "trial_aborted":
            src.problem = f"aborted during recording ({entry.get('reason') or 'no reason given'})"
            continue
        if entry.get("qa") == "fail":
            src.problem = f"failed QA when recorded ({entry.get('qa_reason') or 'no reason given'})"
            continue
        try:
            src.labels = read_labels(session.path, n)
        except LabelError as e:
            src.problem = f"labels cannot be read: {e}"
            continue
        if src.labels is None:
            src.problem = f"has no labels; run `rig label {session.path}`"
            continue
        src.labels_path = label_path(session.path, n)
        if src.labels.qa == "fail":
            note = f": {src.labels.note}" if src.labels.note else ""
            src.problem = f"rejected by {src.labels.labeller} in review{note}"
        elif src.labels.file != src.path.name:
            src.problem = (
                f"its labels are for {src.labels.file}, not the newest attempt "
                f"{src.path.name}; label it again"
            )
    return out


def qa_problems(trial: TrialData, source: TrialSource, sha256: str, qa: QAConfig) -> list[str]:
    """What is wrong with a decoded trial, one phrase per problem."""
    out = []
    if source.journal_sha256 and source.journal_sha256 != sha256:
        out.append("sha256 differs from the journal's: the file changed or is corrupt")
    if source.labels is not None and source.labels.file_sha256 != sha256:
        out.append(
            f"labels were made for another version of the file; run `rig label "
            f"{source.session_dir}` again"
        )
    status = trial.outcome.get("status", "")
    if status and status != "complete":
        out.append(f"recording {status} ({trial.outcome.get('reason') or 'no reason given'})")
    if trial.outcome.get("qa") == "fail":
        out.append(f"failed QA when recorded ({trial.outcome.get('qa_reason') or 'no reason'})")
    for topic in qa.required_topics:
        if trial.topics.get(topic, 0) == 0:
            out.append(f"missing topic {topic}")
    for key, value in sorted(trial.outcome.items()):
        if key.startswith("dropped/"):
            topic = key.removeprefix("dropped")
            try:
                dropped = int(value)
            except ValueError:
                continue
            if topic in qa.required_topics and dropped > qa.max_dropped:
                out.append(f"{dropped} messages dropped on {topic}")
    if len(trial.board_seq) > 1:
        gaps = int(np.count_nonzero(np.diff(trial.board_seq) % 65536 != 1))
        if gaps > qa.max_sequence_gaps:
            out.append(f"{gaps} sequence gaps on {BOARD}")
        declared = trial.channel_metadata.get(BOARD, {}).get("rate_hz")
        if declared:
            span = (trial.board_t[-1] - trial.board_t[0]) / 1e9
            rate = (len(trial.board_t) - 1) / span if span > 0 else 0.0
            if abs(rate / float(declared) - 1) > qa.rate_tolerance:
                out.append(f"{BOARD} ran at {rate:.1f} Hz, declared {declared} Hz")
    return out


def load_config_file(path: Path) -> dict:
    """A build or label config file: TOML, or JSON by its suffix."""
    import tomllib

    path = Path(path)
    try:
        text = path.read_text()
        return json.loads(text) if path.suffix == ".json" else tomllib.loads(text)
    except (OSError, ValueError) as e:
        raise DatasetError(f"config file {path} cannot be read: {e}") from e
