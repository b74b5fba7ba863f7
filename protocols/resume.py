"""Pick a session up where it stopped: recover what a crash left, find what is left to run.

Nothing is overwritten or deleted: a leftover `.partial` is kept and recovered beside
itself as `.recovered.mcap` (status `crashed`); a trial that has no good file yet is run
again into a new file (`trial-NNNN.rN.mcap`) that supersedes the older ones.
"""

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

from acquisition import Session
from acquisition.recovery import recover_trials


@dataclass
class ResumePlan:
    """What `rig run --resume` found and what it will run."""

    trials: list[int]  # still to run, in schedule order
    good: dict[int, str] = field(default_factory=dict)  # trial -> the file that stands
    recovered: list[str] = field(default_factory=list)  # partials recovered just now
    problems: list[str] = field(default_factory=list)


def plan_resume(session: Session, n: int) -> ResumePlan:
    """Recover leftover partials (journalled as crashed) and list the trials to run again.

    A trial stands when its newest attempt is a finished file that the journal records as
    finished with the same sha256 and without a failed quality gate.
    """
    journal = session.journal
    recovered = [r.partial.name for r in recover_trials(session) if not r.earlier]
    last_word = {}
    for entry in journal.entries():
        if entry["kind"] in ("trial_finished", "trial_aborted") and entry.get("file"):
            last_word[entry["file"]] = entry
    good, problems = {}, []
    for index in range(1, n + 1):
        latest = session.latest_attempt(index)
        if latest is None or latest.state != "finished":
            continue
        entry = last_word.get(latest.path.name)
        if entry is None or entry["kind"] != "trial_finished" or entry.get("qa") == "fail":
            continue
        if _sha256(latest.path) != entry.get("sha256"):
            problems.append(
                f"{latest.path.name} differs from the sha256 the journal recorded; it is kept "
                "as it is and the trial is run again"
            )
            continue
        good[index] = latest.path.name
    trials = [i for i in range(1, n + 1) if i not in good]
    return ResumePlan(trials, good, recovered, problems)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
